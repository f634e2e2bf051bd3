//! Everything a run writes besides its numbers: the sweep plots, the slice montages and top
//! views, the 3-D exports (voxels and meshes), and beneath them [`io`] (files written through a temporary name, the
//! PNG and SVG savers, the folder lock) and [`font`] (the label font).
//!
//! [`io`] and [`font`] are the bottom floor: they use nothing of the sweep, the renders, the
//! plots, the CLI or the GPU, so that the sweep writes its CSV and JSON through them as the
//! pictures do.

pub mod export;
pub mod font;
pub mod io;
pub mod mesh;
pub mod plots;
pub mod render;
