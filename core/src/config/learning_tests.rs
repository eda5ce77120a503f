//! `[learning]`: defaults, `$STATE_DIRECTORY`, explicit values, refusals.

use std::path::PathBuf;

use super::*;

use super::load::tests::{config_file, env};

#[test]
fn default_is_enabled_in_memory() {
    let c = Config::default();
    assert!(c.learning.enabled);
    assert_eq!(c.learning.state_dir, None);
    assert_eq!(c.learning.state_dir_source, StateDirSource::None);
}

#[test]
fn state_directory_env_is_the_default_state_dir() {
    let c = load_with_env(None, env(&[("STATE_DIRECTORY", "/var/lib/crane-planner")])).unwrap();
    assert_eq!(
        c.learning.state_dir,
        Some(PathBuf::from("/var/lib/crane-planner"))
    );
    assert_eq!(
        c.learning.state_dir_source,
        StateDirSource::StateDirectoryEnv
    );
    // Several StateDirectory= entries: the first.
    let c = load_with_env(None, env(&[("STATE_DIRECTORY", "/var/lib/a:/var/lib/b")])).unwrap();
    assert_eq!(c.learning.state_dir, Some(PathBuf::from("/var/lib/a")));
}

#[test]
fn the_file_wins_over_state_directory() {
    let (_dir, p) = config_file("[learning]\nstate_dir = \"/srv/learned\"\n");
    let c = load_with_env(Some(&p), env(&[("STATE_DIRECTORY", "/var/lib/x")])).unwrap();
    assert_eq!(c.learning.state_dir, Some(PathBuf::from("/srv/learned")));
    assert_eq!(c.learning.state_dir_source, StateDirSource::Config);
    // An explicit "" opts out of persistence even under systemd.
    std::fs::write(&p, "[learning]\nstate_dir = \"\"\n").unwrap();
    let c = load_with_env(Some(&p), env(&[("STATE_DIRECTORY", "/var/lib/x")])).unwrap();
    assert_eq!(c.learning.state_dir, None);
    assert_eq!(c.learning.state_dir_source, StateDirSource::None);
}

#[test]
fn enabled_from_file_and_environment() {
    let c = from_toml_str("[learning]\nenabled = false\n").unwrap();
    assert!(!c.learning.enabled);
    let c = load_with_env(None, env(&[("CRANE_PLANNER__LEARNING__ENABLED", "false")])).unwrap();
    assert!(!c.learning.enabled);
    let c = load_with_env(
        None,
        env(&[("CRANE_PLANNER__LEARNING__STATE_DIR", "/tmp/learned")]),
    )
    .unwrap();
    assert_eq!(c.learning.state_dir, Some(PathBuf::from("/tmp/learned")));
}

#[test]
fn bad_learning_values_are_refused() {
    let e = from_toml_str("[learning]\nenable = true\n").unwrap_err();
    assert!(e.mentions("learning", "unknown field `enable`"), "{e}");
    let e = from_toml_str("[learning]\nenabled = \"maybe\"\n").unwrap_err();
    assert!(
        e.mentions("learning.enabled", "must be true or false"),
        "{e}"
    );
    let e = from_toml_str("[learning]\nstate_dir = \" /var/lib/x\"\n").unwrap_err();
    assert!(e.mentions("learning.state_dir", "blanks"), "{e}");
}
