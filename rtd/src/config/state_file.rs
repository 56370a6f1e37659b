//! The rule for the homing state file's path (`state_file`, `--state-file`), once for both. Where the
//! file goes by default and whether it may be trusted at startup is `persist::file`'s.

use std::path::{Component, Path};

/// The rule for `state_file` and `--state-file`: an absolute path of a file, UTF-8, without NUL (the
/// error is the message with the fix). A relative path is refused because it depends on the working
/// directory: two instances started in one directory would share it.
///
/// # Errors
/// The reason and the fix.
pub fn check_state_file(path: &Path) -> Result<(), &'static str> {
    /// The way out every message ends with.
    macro_rules! or_default {
        () => {
            "or leave the key out for the default, one file per instance in the user's or the service's state \
             directory"
        };
    }
    let text = path.as_os_str().as_encoded_bytes();
    if text.is_empty() {
        return Err(concat!("must be a file path, ", or_default!()));
    }
    if text.contains(&0) {
        return Err(concat!(
            "contains a NUL byte, which no file path can hold: give e.g. /var/lib/rtd/arm.state.toml, ",
            or_default!()
        ));
    }
    if path.to_str().is_none() {
        return Err(concat!("is not UTF-8: give a UTF-8 path, ", or_default!()));
    }
    if !path.is_absolute() {
        return Err(concat!(
            "must be an absolute path: a relative one depends on the working directory (two instances started \
             in one directory would share it); give e.g. /var/lib/rtd/arm.state.toml, ",
            or_default!()
        ));
    }
    let last = path.components().next_back();
    let names_dir = text.ends_with(b"/")
        || matches!(
            last,
            None | Some(Component::RootDir | Component::ParentDir | Component::CurDir)
        )
        || path.is_dir();
    if names_dir {
        return Err(concat!(
            "names a directory, not a file: give a file in it, e.g. /var/lib/rtd/arm.state.toml, ",
            or_default!()
        ));
    }
    Ok(())
}
