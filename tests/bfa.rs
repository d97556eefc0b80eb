//! The one integration-test binary (ripgrep style): each module of tests/ is one concern.

mod arm_contacts;
mod bad_input;
mod bad_model;
mod bad_plan;
mod bench;
mod check;
mod common;
mod coop_oracle;
mod fuzz;
mod harness;
mod joint_ranges;
mod mujoco_contacts;
mod oracle;
mod record;
mod scenes;
mod shorten;
