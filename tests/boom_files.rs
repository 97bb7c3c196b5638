//! Boom files (interface.md "boom.toml"): the embedded default boom loads,
//! and every broken file in `tests/bad_inputs/` is refused with an input
//! error (exit code 2) whose message names the file and what is wrong.

use std::path::{Path, PathBuf};

use boomplan::Error;
use boomplan::config::{
    DEFAULT_BOOM_TOML, MAX_LINKS, annotated_example, default_boom, load_boom, parse_boom,
};

fn bad_inputs() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_inputs");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("tests/bad_inputs exists")
        .map(|e| e.expect("readable entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

/// The fragment of the first line `# expect: <fragment>`.
fn expected_fragment(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let first = text.lines().next().unwrap_or_default();
    first
        .strip_prefix("# expect: ")
        .unwrap_or_else(|| panic!("{}: first line must be `# expect: ...`", path.display()))
        .trim()
        .to_string()
}

/// Loads `path`, which must fail with an input error naming the file and
/// containing `fragment`.
fn assert_refused(path: &Path, fragment: &str) {
    let err = match load_boom(path) {
        Ok(_) => panic!("{}: loaded, expected an error", path.display()),
        Err(e) => e,
    };
    assert_eq!(err.exit_code(), 2, "{}: {err}", path.display());
    let Error::Input { file, msg } = &err else {
        panic!("{}: expected Error::Input, got {err:?}", path.display());
    };
    let name = path.file_name().unwrap().to_str().unwrap();
    assert!(
        file.ends_with(name),
        "{}: file {file:?} not named",
        path.display()
    );
    let shown = err.to_string();
    assert!(
        shown.contains(name),
        "message does not name the file: {shown}"
    );
    assert!(
        msg.contains(fragment),
        "{}: message\n  {msg}\ndoes not contain\n  {fragment}",
        path.display()
    );
}

/// The valid two-link boom that each file in `tests/bad_inputs/` (except
/// `boom_zero_links.toml`) breaks in one place.
const TWO_LINK: &str = r#"name = "two-link test boom"
gravity = 9.81
base = [0.0, 2.0]

[[links]]
name = "A"
length = 6.0
mass = 900.0
ei = 5.0e7
modes = 2
damping_ratio = 0.02
point_masses = [{ x = 6.0, mass = 80.0 }]
joint_limits = [0.5, 1.5]
  [links.cylinder]
  parent_point = [1.0, 0.0]
  link_point = [2.0, 0.0]
  length_range = [1.2, 2.2]
  bore_mm = 160.0
  rod_mm = 100.0
  valve_flow_lpm = 60.0
  [links.control]
  kp = 5.0
  kd = 0.5

[[links]]
name = "B"
length = 5.0
mass = 500.0
ei = 2.0e7
point_masses = [{ x = 0.5, mass = 40.0 }, { x = 5.0, mass = 60.0 }]
joint_limits = [-1.0, 0.2]

[hydraulics]
supply_bar = 320.0
tank_bar = 3.0

[limits]
tip_speed = 1.0
joint_acceleration = 0.3
force_margin = 0.85
"#;

#[test]
fn reference_two_link_boom_loads() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("boom.toml");
    std::fs::write(&p, TWO_LINK).unwrap();
    let b = load_boom(&p).expect("valid");
    assert_eq!(b.links.len(), 2);
    // Each bad input differs from it in one line (plus its comment): one
    // line added, removed, or replaced.
    for path in bad_inputs() {
        let text = std::fs::read_to_string(&path).unwrap();
        if path.ends_with("boom_zero_links.toml") {
            continue;
        }
        let ours: Vec<&str> = text.lines().skip(1).collect();
        let base: Vec<&str> = TWO_LINK.lines().collect();
        let changed = ours.iter().filter(|l| !base.contains(l)).count()
            + base.iter().filter(|l| !ours.contains(l)).count();
        assert!(
            (1..=2).contains(&changed),
            "{}: {changed} lines differ",
            path.display()
        );
    }
}

#[test]
fn default_boom_parses_and_validates() {
    let b = parse_boom(DEFAULT_BOOM_TOML, "default_boom.toml").expect("valid");
    assert_eq!(b, default_boom());
    b.validate("default_boom.toml").expect("valid");
    assert_eq!(annotated_example(), DEFAULT_BOOM_TOML);
    // Loaded from disk it is the same boom.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("boom.toml");
    std::fs::write(&p, DEFAULT_BOOM_TOML).unwrap();
    assert_eq!(load_boom(&p).unwrap(), b);
    // Every joint has a range, a cylinder and gains.
    for (i, l) in b.links.iter().enumerate() {
        let r = l.joint_range().expect("range");
        assert!(r[0] < r[1], "link {}", i + 1);
        assert!(l.cylinder.is_some() && l.control.is_some());
    }
}

#[test]
fn every_bad_input_is_refused_with_its_message() {
    let files = bad_inputs();
    assert!(files.len() >= 14, "only {} bad inputs", files.len());
    for path in &files {
        let name = path.file_name().unwrap().to_str().unwrap();
        assert!(name.starts_with("boom_"), "{name}: named boom_<what>.toml");
        assert_refused(path, &expected_fragment(path));
    }
}

#[test]
fn syntax_error_gives_line_and_column() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_inputs/boom_syntax.toml");
    let err = load_boom(&path).unwrap_err().to_string();
    assert!(err.contains("line ") && err.contains(", column "), "{err}");
}

#[test]
fn too_many_links_names_the_limit() {
    // The default boom's last section repeated MAX_LINKS + 1 times.
    let text = DEFAULT_BOOM_TOML;
    let start = text.rfind("[[links]]").unwrap();
    let end = text.find("[hydraulics]").unwrap();
    let link = &text[start..end];
    let mut big = String::from("name = \"long\"\n");
    for _ in 0..=MAX_LINKS {
        big.push_str(link);
    }
    big.push_str("[limits]\njoint_acceleration = 0.2\n");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("boom_101_links.toml");
    std::fs::write(&p, &big).unwrap();
    assert_refused(
        &p,
        "key links: expected at most 100 links (the limit), got 101",
    );
    // And one link fewer is accepted.
    let one_less = big.replacen(link, "", 1);
    std::fs::write(&p, &one_less).unwrap();
    assert_eq!(load_boom(&p).unwrap().links.len(), MAX_LINKS);
}

#[test]
fn unreadable_file_is_an_io_error() {
    let err = load_boom(Path::new("/nonexistent/boom.toml")).unwrap_err();
    assert!(matches!(err, Error::Io { .. }), "{err:?}");
    assert_eq!(err.exit_code(), 2);
}
