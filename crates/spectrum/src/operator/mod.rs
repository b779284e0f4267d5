//! The operators: a [`laplacian::Laplacian`] is a stiffness S and a mass M restricted to the
//! unknowns of a boundary condition, built from a clean mesh by linear FEM ([`cotan`], [`mass`]),
//! from any triangle soup by the tufted Laplacian ([`tufted`] on the intrinsic cover of
//! [`intrinsic`]), or from a point cloud ([`pointcloud`]: local Delaunay fans on tangent planes fitted
//! with [`svd3`], thinned by voxels in `subsample`); all stored as [`sparse`] CSC.

pub mod cotan;
pub mod intrinsic;
pub mod laplacian;
pub mod mass;
pub mod pointcloud;
pub mod sparse;
pub(crate) mod subsample;
pub mod svd3;
pub mod tufted;
