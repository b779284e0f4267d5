//! Times the point-cloud Laplacian (S and M only, no eigensolve) on an XYZ file, for
//! `benches/compare_robust.py`: `robust_laplacian_time FILE THREADS REPEATS` prints one JSON line
//! with the best and median wall times over the repeats and the total mass.

use std::time::Instant;

use spectrum::pointcloud::{point_cloud_laplacian, PointCloud, PointCloudOptions};

/// The binary's allocator (crates/cli), so that timings here are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (path, threads, repeats) = match args.as_slice() {
        [_, p, t, r] => (p.clone(), t.parse::<usize>()?, r.parse::<usize>()?),
        _ => return Err("usage: robust_laplacian_time FILE THREADS REPEATS".into()),
    };
    let soup = spectrum::io::read_path(path.as_ref())?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let options = PointCloudOptions {
        parallel: threads > 1,
        ..Default::default()
    };
    let mut times = Vec::new();
    let mut mass = 0.0;
    for _ in 0..repeats.max(1) {
        let started = Instant::now();
        let l = pool.install(|| {
            let (cloud, _) = PointCloud::new(&soup.positions)?;
            point_cloud_laplacian(&cloud, &options)
        })?;
        times.push(started.elapsed().as_secs_f64());
        mass = l.mass.iter().sum();
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{{\"best\": {}, \"median\": {}, \"mass\": {mass}}}",
        times[0],
        times[times.len() / 2]
    );
    Ok(())
}
