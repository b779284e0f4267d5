//! Times the point-cloud Laplacian (S and M only, no eigensolve) on an XYZ file, for
//! `benches/compare_robust.py`: `robust_laplacian_time FILE THREADS REPEATS` prints one JSON line
//! with the best and median wall times over the repeats and the total mass. THREADS may be a
//! comma-separated list (`1,2`): then each repeat runs every thread count in turn, so that all of
//! them see the same moments of a shared machine, and the line also has, for each later count,
//! the median over the repeats of the first count's time over its own (`paired`).

use std::collections::BTreeMap;
use std::time::Instant;

use spectrum::pointcloud::{point_cloud_laplacian, PointCloud, PointCloudOptions};

/// The binary's allocator (crates/cli), so that timings here are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (path, threads, repeats) = match args.as_slice() {
        [_, p, t, r] => (
            p.clone(),
            t.split(',')
                .map(str::parse::<usize>)
                .collect::<Result<Vec<_>, _>>()?,
            r.parse::<usize>()?.max(1),
        ),
        _ => return Err("usage: robust_laplacian_time FILE THREADS[,THREADS...] REPEATS".into()),
    };
    let soup = spectrum::io::read_path(path.as_ref())?;
    let pools = threads
        .iter()
        .map(|&t| rayon::ThreadPoolBuilder::new().num_threads(t).build())
        .collect::<Result<Vec<_>, _>>()?;
    let mut times = vec![Vec::new(); threads.len()];
    let mut mass = 0.0;
    for _ in 0..repeats {
        for ((pool, &t), times) in pools.iter().zip(&threads).zip(&mut times) {
            let options = PointCloudOptions {
                parallel: t > 1,
                ..Default::default()
            };
            let started = Instant::now();
            let l = pool.install(|| {
                let (cloud, _) = PointCloud::new(&soup.positions)?;
                point_cloud_laplacian(&cloud, &options)
            })?;
            times.push(started.elapsed().as_secs_f64());
            mass = l.mass.iter().sum();
        }
    }
    let summary = |t: &[f64]| {
        let best = t.iter().copied().fold(f64::INFINITY, f64::min);
        format!("\"best\": {best}, \"median\": {}", median(t.to_vec()))
    };
    if threads.len() == 1 {
        println!("{{{}, \"mass\": {mass}}}", summary(&times[0]));
        return Ok(());
    }
    let per_count: BTreeMap<usize, String> = threads
        .iter()
        .zip(&times)
        .map(|(&t, times)| (t, format!("\"{t}\": {{{}}}", summary(times))))
        .collect();
    let paired: Vec<String> = threads
        .iter()
        .zip(&times)
        .skip(1)
        .map(|(&t, own)| {
            let ratios = times[0].iter().zip(own).map(|(a, b)| a / b).collect();
            format!("\"{t}\": {}", median(ratios))
        })
        .collect();
    println!(
        "{{\"threads\": {{{}}}, \"paired\": {{{}}}, \"mass\": {mass}}}",
        per_count.into_values().collect::<Vec<_>>().join(", "),
        paired.join(", ")
    );
    Ok(())
}
