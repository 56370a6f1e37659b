//! identify's `[joint]` snippet as synthesize's plant: the keys of rtd-model's `JointParams` are taken
//! (missing ones keep the values given), anything else in the file (confidence intervals, fit figures,
//! other tables) is listed as ignored, so a richer snippet still reads and nothing is dropped silently.

use std::path::Path;

use anyhow::Context as _;
use rtd_model::params::JointParams;

/// The joint of `path`'s `[joint]` table over `base`, and the keys that were ignored.
///
/// # Errors
/// The file cannot be read, is not TOML, has no `[joint]` table, or a joint key is not a number.
pub fn read_joint_snippet(path: &Path, base: JointParams) -> anyhow::Result<(JointParams, Vec<String>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("read {}", path.display()))?;
    let doc: toml::Table = toml::from_str(&text).with_context(|| format!("parse {}", path.display()))?;
    let mut ignored: Vec<String> = doc.keys().filter(|k| *k != "joint").cloned().collect();
    let joint = doc
        .get("joint")
        .and_then(toml::Value::as_table)
        .with_context(|| {
            format!(
                "{}: no [joint] table (identify's snippet has one)",
                path.display()
            )
        })?;
    let mut out = base;
    for (key, value) in joint {
        let slot = match key.as_str() {
            "inertia_kgm2" => &mut out.inertia_kgm2,
            "torque_constant_nm_per_a" => &mut out.torque_constant_nm_per_a,
            "viscous_damping_nms_per_rad" => &mut out.viscous_damping_nms_per_rad,
            "gear_ratio" => &mut out.gear_ratio,
            "oil_damping_nms_per_rad" => &mut out.oil_damping_nms_per_rad,
            _ => {
                ignored.push(format!("joint.{key}"));
                continue;
            }
        };
        *slot = value
            .as_float()
            .or_else(|| value.as_integer().map(|i| i as f64))
            .with_context(|| format!("{}: joint.{key} = {value} is not a number", path.display()))?;
    }
    out.validate()
        .with_context(|| format!("{}: the joint it gives is not valid", path.display()))?;
    Ok((out, ignored))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_keys_are_read_and_the_rest_listed() {
        let dir = std::env::temp_dir().join(format!("jd-joint-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("j.toml");
        std::fs::write(
            &f,
            "[joint]\ninertia_kgm2 = 1.1e-5\noil_damping_nms_per_rad = 0.0111\ninertia_ci95 = [1.0e-5, 1.2e-5]\n\n[fit]\nrms = 1e-3\n",
        )
        .unwrap();
        let (j, ignored) = read_joint_snippet(&f, JointParams::paper_nominal()).unwrap();
        assert_eq!(j.inertia_kgm2, 1.1e-5);
        assert_eq!(j.oil_damping_nms_per_rad, 0.0111);
        assert_eq!(
            j.torque_constant_nm_per_a,
            JointParams::paper_nominal().torque_constant_nm_per_a
        );
        assert_eq!(ignored, vec!["fit".to_string(), "joint.inertia_ci95".to_string()]);
        std::fs::write(&f, "[joint]\ninertia_kgm2 = \"big\"\n").unwrap();
        let err = read_joint_snippet(&f, JointParams::paper_nominal()).unwrap_err();
        assert!(format!("{err:#}").contains("joint.inertia_kgm2"), "{err:#}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
