#![no_main]
use libfuzzer_sys::fuzz_target;

// A point cloud: read, then the point-cloud Laplacian of small clouds.
fuzz_target!(|data: &[u8]| {
    let Ok(soup) = spectrum::io::read_bytes(data, spectrum::io::Format::Xyz, None) else {
        return;
    };
    if soup.positions.len() > specunion_fuzz::SOLVE_UP_TO {
        return;
    }
    if let Ok((cloud, _)) = spectrum::PointCloud::new(&soup.positions) {
        let _ = spectrum::Laplacian::point_cloud(
            &cloud,
            &spectrum::PointCloudOptions::default(),
            spectrum::BoundaryCondition::Dirichlet,
        );
    }
});
