//! `gait report OUT [--out OUT/report]`: the biomechanical comparison and the gait report of every subject
//! directory of `OUT` (see `crate::report`). Writes `report.md`, `report.html`, `report.json` and
//! `figures/*.png|svg` atomically, then prints the report's path and a Table I summary.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use super::fsio::OutputSet;
use crate::report::Report;

/// `gait report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The output folder of `gait optimize` / `gait validate`: one directory per subject (`s01`, …).
    pub out_dir: PathBuf,
    /// Where to write the report (default: OUT/report).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs `gait report`.
pub fn run(a: ReportArgs) -> Result<()> {
    let dest = a.out.clone().unwrap_or_else(|| a.out_dir.join("report"));
    if crate::report::study::is_study(&a.out_dir) {
        return study_report(&a.out_dir, &dest);
    }
    let report = Report::build(&a.out_dir, &dest)?;
    let files = report.files()?;
    write_set(&dest, files)?;
    println!("report: {}", dest.join("report.html").display());
    println!("        {}", dest.join("report.md").display());
    print!("{}", report.table_i_summary());
    Ok(())
}

/// `gait report STUDY_OUT`: the population report of a `gait study` output (see `crate::report::study`).
fn study_report(dir: &std::path::Path, dest: &std::path::Path) -> Result<()> {
    let files = crate::report::study::study_report_files(dir)?;
    write_set(dest, files)?;
    println!("study report: {}", dest.join("report.md").display());
    Ok(())
}

/// Writes the report's files as one set (its manifest `report.outputs.json` last).
fn write_set(dest: &std::path::Path, files: Vec<(PathBuf, Vec<u8>)>) -> Result<()> {
    std::fs::create_dir_all(dest.join("figures"))
        .with_context(|| format!("{}: cannot create the report folder", dest.display()))?;
    let mut set = OutputSet::new(
        dest,
        gait_optimizer::outputs::REPORT_MANIFEST,
        "gait report",
    );
    for (rel, bytes) in files {
        let name = rel
            .to_str()
            .with_context(|| format!("{}: not a UTF-8 file name", rel.display()))?;
        set.add(name, bytes);
    }
    set.commit()
        .with_context(|| format!("{}: report not written", dest.display()))
}
