//! End-to-end tests of `gait model import|build|info`, good and bad input.

mod common;
use common::*;
use std::path::Path;

/// Only the given files in `dir` (no leftovers from atomic writes).
fn assert_dir_holds(dir: &Path, names: &[&str]) {
    let mut have: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    have.sort();
    let mut want: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(have, want);
}

/// A small valid OpenSim 3.0 model: pelvis on a free joint, a femur on a 2-rotation hip.
fn tiny_osim() -> String {
    let lin =
        "<function><LinearFunction><coefficients>1 0</coefficients></LinearFunction></function>";
    let zero = "<function><Constant><value>0</value></Constant></function>";
    let ax = |n: &str, c: &str, a: &str, f: &str| {
        format!(
            "<TransformAxis name=\"{n}\"><coordinates>{c}</coordinates><axis>{a}</axis>{f}</TransformAxis>"
        )
    };
    let co = |n: &str, m: &str| {
        format!(
            "<Coordinate name=\"{n}\"><motion_type>{m}</motion_type><range>-1 1</range></Coordinate>"
        )
    };
    let body = |name: &str, joint: &str, parent: &str, coords: String, axes: String| {
        format!(
            "<Body name=\"{name}\"><mass>8</mass><mass_center>0 -0.1 0</mass_center><inertia_xx>0.1</inertia_xx>\
             <inertia_yy>0.02</inertia_yy><inertia_zz>0.1</inertia_zz><inertia_xy>0</inertia_xy><inertia_xz>0</inertia_xz>\
             <inertia_yz>0</inertia_yz><Joint><CustomJoint name=\"{joint}\"><parent_body>{parent}</parent_body>\
             <location_in_parent>0 0 0</location_in_parent><orientation_in_parent>0 0 0</orientation_in_parent>\
             <location>0 0 0</location><orientation>0 0 0</orientation><CoordinateSet><objects>{coords}</objects>\
             </CoordinateSet><SpatialTransform>{axes}</SpatialTransform></CustomJoint></Joint></Body>\n"
        )
    };
    let pelvis = body(
        "pelvis",
        "ground_pelvis",
        "ground",
        [
            co("pelvis_tilt", "rotational"),
            co("pelvis_list", "rotational"),
            co("pelvis_rotation", "rotational"),
            co("pelvis_tx", "translational"),
            co("pelvis_ty", "translational"),
            co("pelvis_tz", "translational"),
        ]
        .concat(),
        [
            ax("rotation1", "pelvis_tilt", "0 0 1", lin),
            ax("rotation2", "pelvis_list", "1 0 0", lin),
            ax("rotation3", "pelvis_rotation", "0 1 0", lin),
            ax("translation1", "pelvis_tx", "1 0 0", lin),
            ax("translation2", "pelvis_ty", "0 1 0", lin),
            ax("translation3", "pelvis_tz", "0 0 1", lin),
        ]
        .concat(),
    );
    let femur = body(
        "femur_r",
        "hip_r",
        "pelvis",
        [
            co("hip_flexion_r", "rotational"),
            co("hip_adduction_r", "rotational"),
        ]
        .concat(),
        [
            ax("rotation1", "hip_flexion_r", "0 0 1", lin),
            ax("rotation2", "hip_adduction_r", "1 0 0", lin),
            ax("rotation3", "", "0 1 0", zero),
        ]
        .concat(),
    );
    format!(
        "<?xml version=\"1.0\"?>\n<OpenSimDocument Version=\"30000\"><Model name=\"tiny\"><BodySet><objects>\n\
         <Body name=\"ground\"><mass>0</mass><Joint /></Body>\n{pelvis}{femur}</objects></BodySet></Model>\
         </OpenSimDocument>\n"
    )
}

#[test]
fn import_tiny_model() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.osim"), tiny_osim()).unwrap();
    let o = gait(
        &["model", "import", "tiny.osim", "--out", "tiny.toml"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let t = std::fs::read_to_string(dir.path().join("tiny.toml")).unwrap();
    assert!(t.starts_with("# ") && t.contains("hip_adduction_r"));
    assert_dir_holds(dir.path(), &["tiny.osim", "tiny.toml"]);
}

#[test]
fn import_reproduces_the_committed_description() {
    let Some(osim) = shared_path("reference/laas_wholebody_model/wholebody_generic.osim") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("wholebody.toml");
    let o = gait(
        &[
            "model",
            "import",
            osim.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let fresh = std::fs::read_to_string(&out).unwrap();
    let committed = std::fs::read_to_string(repo().join("models/wholebody.toml")).unwrap();
    assert_eq!(fresh, committed, "models/wholebody.toml is stale");
}

#[test]
fn bad_osim_files() {
    let good = tiny_osim();
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        ("truncated.osim", good[..good.len() / 2].to_string(), vec!["truncated.osim", "XML"]),
        (
            "orphan.osim",
            good.replace("<parent_body>pelvis</parent_body>", "<parent_body>hips</parent_body>"),
            vec!["orphan.osim", "hip_r", "hips"],
        ),
        (
            "spline.osim",
            good.replacen(
                "<axis>1 0 0</axis><function><LinearFunction><coefficients>1 0</coefficients></LinearFunction>",
                "<axis>1 0 0</axis><function><SimmSpline><x>0 1</x><y>0 1</y></SimmSpline>",
                2,
            ),
            vec!["spline.osim", "SimmSpline"],
        ),
        (
            "negative.osim",
            good.replacen("<mass>8</mass>", "<mass>-8</mass>", 1),
            vec!["negative.osim", "pelvis", "-8"],
        ),
    ];
    for (name, text, needles) in cases {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(name), text).unwrap();
        let o = gait(&["model", "import", name, "--out", "out.toml"], dir.path());
        assert_clean_failure(&o, &needles);
        assert_dir_holds(dir.path(), &[name]);
    }
    let dir = tempfile::tempdir().unwrap();
    let o = gait(
        &["model", "import", "missing.osim", "--out", "out.toml"],
        dir.path(),
    );
    assert_clean_failure(&o, &["missing.osim"]);
    assert_dir_holds(dir.path(), &[]);
}

#[derive(serde::Deserialize)]
struct InfoJson {
    nq: usize,
    nv: usize,
    nu: usize,
    total_mass: f64,
    segments: usize,
    joints: Vec<serde_json::Value>,
    contact_frames: Vec<serde_json::Value>,
    com_height: f64,
}

#[test]
fn build_and_info() {
    let dir = tempfile::tempdir().unwrap();
    let model = repo().join("models/wholebody.toml");
    let s01 = repo().join("models/subjects/s01.toml");
    let out = dir.path().join("s01.urdf");
    let o = gait(
        &[
            "model",
            "build",
            "--subject",
            s01.to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = gait(&["model", "info", "s01.urdf", "--json"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let i: InfoJson = serde_json::from_slice(&o.stdout).expect("info --json is JSON");
    assert_eq!((i.nq, i.nv, i.nu, i.segments), (43, 42, 36, 19));
    assert!((i.total_mass - 71.0).abs() < 1e-9, "{}", i.total_mass);
    assert_eq!(i.joints.len(), 36);
    assert_eq!(i.contact_frames.len(), 6);
    // A standing CoM sits at 50-60 % of the stature (the generic model: 0.933 m of 1.6996 m).
    assert!(
        i.com_height > 0.50 * 1.74 && i.com_height < 0.60 * 1.74,
        "{}",
        i.com_height
    );

    let o = gait(&["model", "info", "s01.urdf"], dir.path());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("nq 43") && text.contains("hip_flexion_r") && text.contains("heel_r"),
        "{text}"
    );

    // --height/--mass, with markers.
    let o = gait(
        &[
            "model",
            "build",
            "--height",
            "1.60",
            "--mass",
            "55",
            "--sex",
            "female",
            "--markers",
            "--model",
            model.to_str().unwrap(),
            "--out",
            "f.urdf",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let u = std::fs::read_to_string(dir.path().join("f.urdf")).unwrap();
    assert!(u.contains("<link name=\"RASIS\"/>"));
    assert_dir_holds(dir.path(), &["s01.urdf", "f.urdf"]);
}

#[test]
fn bad_build_inputs() {
    let model = repo().join("models/wholebody.toml");
    let m = model.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("broken.toml"), "id = \"x\"\nheight = 1.7\nmass = \n").unwrap();
    std::fs::write(
        d.join("neg.toml"),
        "id = \"x\"\nheight = 1.7\nmass = -70.0\nsex = \"male\"\n",
    )
    .unwrap();
    std::fs::write(
        d.join("sex.toml"),
        "id = \"x\"\nheight = 1.7\nmass = 70.0\nsex = \"robot\"\n",
    )
    .unwrap();
    let axis_bad = std::fs::read_to_string(&model).unwrap().replacen(
        "axis = [0.0, 0.0, 1.0]\nrange = [-2.618",
        "axis = [0.0, 0.0, 1.1]\nrange = [-2.618",
        1,
    );
    assert!(axis_bad.contains("1.1]"), "fixture replacement failed");
    std::fs::write(d.join("axis.toml"), axis_bad).unwrap();
    let mass_bad =
        std::fs::read_to_string(&model)
            .unwrap()
            .replacen("mass = 9.3014", "mass = -9.3014", 1);
    std::fs::write(d.join("mass.toml"), mass_bad).unwrap();
    let inputs = [
        "broken.toml",
        "neg.toml",
        "sex.toml",
        "axis.toml",
        "mass.toml",
    ];

    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["--subject", "broken.toml", "--model", m],
            vec!["broken.toml"],
        ),
        (
            vec!["--subject", "neg.toml", "--model", m],
            vec!["neg.toml", "mass", "-70"],
        ),
        (
            vec!["--subject", "sex.toml", "--model", m],
            vec!["sex.toml", "robot"],
        ),
        (
            vec!["--subject", "nope.toml", "--model", m],
            vec!["nope.toml"],
        ),
        (
            vec!["--height", "-1.7", "--mass", "70", "--model", m],
            vec!["height", "-1.7"],
        ),
        (
            vec!["--height", "1.7", "--mass", "0", "--model", m],
            vec!["mass", "0"],
        ),
        (
            vec!["--height", "3", "--mass", "70", "--model", m],
            vec!["height", "3"],
        ),
        (
            vec!["--height", "1.7", "--mass", "70", "--model", "axis.toml"],
            vec!["axis.toml", "hip_flexion_r", "unit"],
        ),
        (
            vec!["--height", "1.7", "--mass", "70", "--model", "mass.toml"],
            vec!["mass.toml", "femur_r", "-9.3014"],
        ),
        (
            vec!["--height", "1.7", "--mass", "70", "--model", "none.toml"],
            vec!["none.toml"],
        ),
    ];
    for (args, needles) in cases {
        let mut a = vec!["model", "build"];
        a.extend(args);
        a.extend(["--out", "out.urdf"]);
        let o = gait(&a, d);
        assert_clean_failure(&o, &needles);
        assert_dir_holds(d, &inputs);
    }
    // Missing subject: a usage error from clap, still a clean non-zero exit.
    let o = gait(&["model", "build", "--out", "x.urdf"], d);
    assert!(!o.status.success() && !stderr(&o).contains("panicked"));
    assert_dir_holds(d, &inputs);
    // Output into a missing directory.
    let o = gait(
        &[
            "model",
            "build",
            "--height",
            "1.7",
            "--mass",
            "70",
            "--model",
            m,
            "--out",
            "no/dir/x.urdf",
        ],
        d,
    );
    assert_clean_failure(&o, &["no/dir"]);
}

#[test]
fn bad_info_inputs() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bad.urdf"),
        "<robot name=\"x\"><link name=\"a\">",
    )
    .unwrap();
    let o = gait(&["model", "info", "bad.urdf"], dir.path());
    assert_clean_failure(&o, &["bad.urdf"]);
    let o = gait(&["model", "info", "missing.urdf", "--json"], dir.path());
    assert_clean_failure(&o, &["missing.urdf"]);
}
