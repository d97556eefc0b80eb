//! The `<custom>` section: the settings (`bfa_cell`, `bfa_bounds` numerics) and the
//! `bfa_constraint_*` text entries, read from the compiled model (the constraints'
//! parser, which needs no MuJoCo, is `constraints`).

use mujoco_rs::wrappers::mj_model::MjtObjBase;
use nalgebra::Vector3;

use super::constraints::TextEntry;
use super::{Extractor, ModelError, obj_name};
use crate::scene::{Bounds, Dim, ModelSettings};

impl Extractor<'_> {
    /// The text entries named `bfa_constraint*`, in the model's order.
    pub(super) fn constraint_entries(&self) -> Vec<TextEntry> {
        let m = self.m;
        let ntext = m.ffi().ntext as usize;
        let mut out = Vec::new();
        for t in 0..ntext {
            let label = obj_name(m, MjtObjBase::mjOBJ_TEXT, t, "text");
            if !label.starts_with("bfa_constraint") {
                continue;
            }
            let adr = m.text_adr()[t] as usize;
            let size = m.text_size()[t] as usize;
            let text: String = m.text_data()[adr..adr + size]
                .iter()
                .take_while(|&&c| c != 0)
                .map(|&c| c as u8 as char)
                .collect();
            out.push(TextEntry { label, text });
        }
        out
    }

    /// The settings from `<custom>` numerics; `bfa_bounds` has 4 numbers for planar `dim`,
    /// 6 for spatial.
    pub(super) fn settings(&self, dim: Dim) -> Result<ModelSettings, ModelError> {
        let m = self.m;
        let numeric = |name: &str| -> Option<Vec<f64>> {
            let id = m.name_to_id(MjtObjBase::mjOBJ_NUMERIC, name)?;
            let adr = m.numeric_adr()[id] as usize;
            let size = m.numeric_size()[id] as usize;
            Some(m.numeric_data()[adr..adr + size].to_vec())
        };
        let mut s = ModelSettings::default();
        if let Some(v) = numeric("bfa_cell") {
            if v.len() != 1 || !v[0].is_finite() || v[0] <= 0.0 {
                return Err(self.err(
                    "custom numeric 'bfa_cell'",
                    format!("must be one positive number of metres, got {v:?}"),
                ));
            }
            s.cell = Some(v[0]);
        }
        if let Some(v) = numeric("bfa_bounds") {
            let bad = v.iter().any(|x| !x.is_finite());
            let b = match (dim, v.len()) {
                (Dim::Planar { z }, 4) if !bad => Bounds {
                    min: Vector3::new(v[0], v[1], z),
                    max: Vector3::new(v[2], v[3], z),
                },
                (Dim::Spatial, 6) if !bad => Bounds {
                    min: Vector3::new(v[0], v[1], v[2]),
                    max: Vector3::new(v[3], v[4], v[5]),
                },
                _ => {
                    return Err(self.err(
                        "custom numeric 'bfa_bounds'",
                        format!(
                            "must be 4 finite numbers (xmin ymin xmax ymax) for planar models or 6 \
                             (xmin ymin zmin xmax ymax zmax) for spatial ones, got {v:?}"
                        ),
                    ));
                }
            };
            if (0..3).any(|i| b.max[i] < b.min[i]) {
                return Err(self.err(
                    "custom numeric 'bfa_bounds'",
                    format!("has a maximum below its minimum: {v:?}"),
                ));
            }
            s.bounds = Some(b);
        }
        Ok(s)
    }
}
