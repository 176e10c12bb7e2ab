//! Visualisation, behind the `viz` feature (on by default): Rerun recordings and live
//! streaming ([`rerun_sink`]), headless wgpu rendering ([`render`]), and the meshes both
//! share ([`mesh`]), and the interactive viewer (`view`, feature `view`). The physics and
//! control modules never depend on this.

pub mod mesh;
pub mod render;
pub mod rerun_sink;
#[cfg(feature = "view")]
pub mod view;
