//! `report.html`: one self-contained page (inline CSS, figures embedded as base64 PNG data URIs), so that it
//! opens offline and can be mailed as one file.

use super::{Figure, Section};
use base64::Engine;
use base64::engine::general_purpose::STANDARD as BASE64;

/// Escapes text for HTML.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            _ => o.push(c),
        }
    }
    o
}

/// Paragraph text with `code` spans.
fn inline(s: &str) -> String {
    escape(s)
        .split('`')
        .enumerate()
        .map(|(i, part)| {
            if i % 2 == 1 {
                format!("<code>{part}</code>")
            } else {
                part.to_string()
            }
        })
        .collect()
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1250px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}th,td{border:1px solid #bbb;padding:3px 7px;\
text-align:right}th{background:#eee}td:first-child,th:first-child{text-align:left}figure{margin:1.5em 0}\
img{max-width:100%;border:1px solid #ddd}figcaption{font-size:0.9em;color:#444}code{background:#f3f3f3}";

/// The HTML page of the report.
pub fn render(sections: &[Section], figures: &[Figure]) -> String {
    let title = sections.first().map_or("Gait report", |s| s.title.as_str());
    let mut o = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n",
        escape(title)
    );
    for (i, s) in sections.iter().enumerate() {
        let h = if i == 0 { "h1" } else { "h2" };
        o.push_str(&format!("<{h}>{}</{h}>\n", escape(&s.title)));
        for p in &s.paragraphs {
            o.push_str(&format!("<p>{}</p>\n", inline(p)));
        }
        for t in &s.tables {
            o.push_str("<table>\n<tr>");
            for h in &t.header {
                o.push_str(&format!("<th>{}</th>", escape(h)));
            }
            o.push_str("</tr>\n");
            for r in &t.rows {
                o.push_str("<tr>");
                for c in r {
                    o.push_str(&format!("<td>{}</td>", escape(c)));
                }
                o.push_str("</tr>\n");
            }
            o.push_str("</table>\n");
        }
        for name in &s.figures {
            if let Some(f) = figures.iter().find(|f| &f.name == name) {
                o.push_str(&format!(
                    "<figure id=\"{n}\"><img alt=\"{n}\" width=\"{w}\" height=\"{h}\" src=\"data:image/png;base64,{}\">\n<figcaption>{}</figcaption></figure>\n",
                    BASE64.encode(&f.png),
                    inline(&f.caption),
                    n = escape(name),
                    w = f.size.0,
                    h = f.size.1,
                ));
            }
        }
    }
    o.push_str("</body>\n</html>\n");
    o
}

/// The page with the 3D viewer's section (`super::viewer`) inserted before the end of its body.
pub fn with_viewer(page: String, viewer: &str) -> String {
    match page.rfind("</body>") {
        Some(i) => format!("{}{viewer}{}", &page[..i], &page[i..]),
        None => page,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn html_is_escaped() {
        assert_eq!(escape("a<b & \"c\">"), "a&lt;b &amp; &quot;c&quot;&gt;");
        assert_eq!(inline("see `x<y`"), "see <code>x&lt;y</code>");
    }
}
