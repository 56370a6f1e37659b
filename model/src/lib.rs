//! rtd-model: the physics of the oil-filled underwater joint, once.
//!
//! The simulator (`rtd-joint-sim`), the daemon's feedforward and the design tool all take their numbers
//! from here, so there is exactly one plant. The model is the paper's (Wu, Wang, Wang, Section 4):
//!
//! - [`params`]: [`JointParams`] (J, k_t, k_b, I, K_d), the paper's nominal values and seeded ±rel
//!   sampling for uncertainty ensembles;
//! - [`oil`]: silicone-oil viscosity at depth (Barus, with the Table 1 erratum μ₀ = 71.3e-3 Pa·s) and the
//!   oil-stirring coefficient K_d from the motor/resolver clearances (Eqs. 30–39);
//! - [`plant`]: the linear model ẍ = −a ẋ + b i_q − d (Eq. 38), stepped in closed form;
//! - [`current_loop`]: the motor board's i_q loop (ideal, first-order lag or delay) with saturation;
//! - [`joint`]: plant and current loop advanced together, exactly;
//! - [`resolver`]: 16-bit motor-shaft angle quantization and noise, as the AD2S1210 reports it.
//!
//! What it deliberately does not do: no I/O, no clocks, no CAN (that is `rtd-can`), no control laws
//! (that is `rtd-control`), no global RNG: every random draw comes from a caller-given seed, so results
//! are deterministic. Nothing here allocates after construction.
//!
//! ```
//! use rtd_model::{JointModel, JointParams, current_loop::CurrentLoopConfig, plant::PlantState};
//! let params = JointParams::paper_nominal().with_oil_damping(rtd_model::oil::rated_depth_oil_damping(80.0));
//! let mut joint = JointModel::new(params, CurrentLoopConfig::default(), PlantState::default())?;
//! joint.set_current_command(0.5);
//! joint.advance(0.1, 0.0);
//! assert!(joint.state().velocity_rad_s > 0.0);
//! # Ok::<(), rtd_model::joint::ModelError>(())
//! ```
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]
#![deny(missing_docs)]

pub mod current_loop;
pub mod joint;
mod linalg;
pub mod oil;
pub mod params;
pub mod plant;
pub mod resolver;

pub use joint::JointModel;
pub use params::JointParams;
pub use plant::{DisturbanceTorques, JointPlant, LinearCoefficients, PlantState};
