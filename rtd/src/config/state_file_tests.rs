//! The `state_file` rule: a path that cannot be a state file of its own is refused with the key, the
//! value (control bytes escaped) and the fix.

use super::*;

fn violation_of(value: &str) -> Violation {
    let text = SIM_DEFAULT_TOML.replace(
        "# state_file = \"/var/lib/rtd/arm.state.toml\"",
        &format!("state_file = {}", toml::Value::String(value.to_owned())),
    );
    match Config::from_toml_str(&text, Mode::Hardware) {
        Err(ConfigError::Invalid(v)) => {
            assert_eq!(v.len(), 1, "{v:#?}");
            v[0].clone()
        }
        other => panic!("{value:?} accepted: {other:?}"),
    }
}

#[test]
fn the_root_a_directory_a_nul_and_a_relative_path_are_refused_with_key_value_and_fix() {
    // Before: "/" and a NUL passed --check-config; a relative path was the default (shared by two instances).
    for (value, says) in [
        ("/", "names a directory"),
        ("/tmp", "names a directory"),
        ("/var/lib/rtd/", "names a directory"),
        ("/var/lib/rtd/..", "names a directory"),
        ("/var/lib/rtd/a\0b", "NUL"),
        ("rtd-state.toml", "absolute path"),
        ("", "must be a file path"),
    ] {
        let v = violation_of(value);
        assert_eq!(v.key, "state_file", "{value:?}");
        assert!(v.message.contains(says), "{value:?}: {}", v.message);
        assert!(
            v.message.contains("leave the key out"),
            "{value:?}: {}",
            v.message
        );
        assert!(
            !v.value.contains('\0'),
            "the value is shown escaped: {:?}",
            v.value
        );
    }
    assert!(violation_of("/var/lib/rtd/a\0b").value.contains("\\0"));
}

#[test]
fn an_absolute_file_path_is_kept_and_the_cli_rule_is_the_same() {
    let text = SIM_DEFAULT_TOML.replace(
        "# state_file = \"/var/lib/rtd/arm.state.toml\"",
        "state_file = \"/var/lib/rtd/arm.state.toml\"",
    );
    let c = Config::from_toml_str(&text, Mode::Hardware).unwrap();
    assert_eq!(c.state_file(), Some(Path::new("/var/lib/rtd/arm.state.toml")));
    assert!(check_state_file(Path::new("/")).is_err());
    use std::os::unix::ffi::OsStrExt;
    let not_utf8 = std::ffi::OsStr::from_bytes(b"/tmp/\xff.toml");
    assert!(
        check_state_file(Path::new(not_utf8))
            .unwrap_err()
            .contains("UTF-8")
    );
}
