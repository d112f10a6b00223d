//! Export of the gaitopt whole-body model to MuJoCo 2.2 MJCF.
//!
//! The exporter itself is the subject of the MJCF/validation issue; this crate is the place it lives, one layer
//! above the optimizer crate (it reads the multibody model, never the other way round).
