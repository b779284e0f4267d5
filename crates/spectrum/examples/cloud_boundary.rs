//! Prints, one per line, the indices (in file order) of the points the point-cloud boundary rule
//! marks: `cargo run --release --example cloud_boundary -- CLOUD.ply`. Used to check the rule against
//! a mesh's true boundary (the mesh's vertices written as a cloud); see `src/pointcloud.rs`.
use spectrum::pointcloud::{local_fans, PointCloud, PointCloudOptions};
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let soup = spectrum::io::read_path(path.as_ref()).unwrap();
    let (cloud, _) = PointCloud::new(&soup.positions).unwrap();
    let fans = local_fans(&cloud, &PointCloudOptions::default()).unwrap();
    let src = cloud.source_indices();
    for (i, &b) in fans.on_boundary.iter().enumerate() {
        if b {
            println!("{}", src[i]);
        }
    }
}
