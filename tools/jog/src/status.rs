//! `jog status`'s word on a joint's homing: what became of its stored homing at the daemon's start
//! ([`rtd_ipc_types::HomingRestore`], carried in every [`JointState`]), so an operator whose joint came up
//! unhomed reads why in the status itself, not only in the daemon's log (issue 14). Pure: values in, text and
//! JSON out. The table and the rest of the status are `render`'s.

use rtd_ipc_types::JointState;
use serde_json::Value;

/// The JSON value of the restore (`"restored"`, `"discarded-angle-mismatch"`, …; an unknown byte as `"?N"`).
pub fn homing_restore_json(j: &JointState) -> Value {
    Value::from(
        j.homing_restore()
            .map_or_else(|e| format!("?{}", e.0), |h| h.as_str().to_owned()),
    )
}

/// Each joint (index) that is unhomed because its stored homing was discarded at start-up, with the reason in a
/// sentence. A joint homed since (set-zero) is left out: the old discard is history.
pub fn discarded_homings(joints: &[JointState]) -> impl Iterator<Item = (u16, &'static str)> + '_ {
    joints
        .iter()
        .zip(0u16..)
        .filter(|(j, _)| !j.homed())
        .filter_map(|(j, i)| Some((i, j.homing_restore().ok()?.discard_reason()?)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtd_ipc_types::HomingRestore;

    #[test]
    fn a_discarded_homing_says_why_until_the_joint_is_homed_again() {
        let mut joints = [JointState::ZERO; 3];
        joints[0].set_homing_restore(HomingRestore::AngleMismatch);
        joints[1].set_homing_restore(HomingRestore::OutsideLimits);
        joints[2].set_homing_restore(HomingRestore::Restored);
        joints[2].set_homed(true);
        let notes: Vec<_> = discarded_homings(&joints).collect();
        assert_eq!(notes.len(), 2, "{notes:?}");
        assert_eq!(notes[0].0, 0);
        assert!(notes[0].1.starts_with("the motor angle differs"), "{notes:?}");
        assert_eq!(notes[1].0, 1);
        assert!(notes[1].1.starts_with("the stored record would put"), "{notes:?}");
        assert_eq!(homing_restore_json(&joints[1]), "discarded-outside-limits");
        assert_eq!(homing_restore_json(&joints[2]), "restored");
        // Homed again (set-zero): the old discard is history.
        joints[0].set_homed(true);
        assert_eq!(discarded_homings(&joints).count(), 1);
    }
}
