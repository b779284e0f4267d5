//! Throughput of the union model on both engines: pairs per second at batch 1 and 1024, on 1
//! and 2 threads.
//!
//! `cargo run --release -p specunion-union --example bench_union -- [MODEL.onnx] [SECONDS]
//! [CHUNK] [ENGINES]` (ENGINES: `native,tract` by default) prints one JSON line per engine
//! (its load time) and per (engine, batch, threads). Batch 1 on t threads: t callers each running
//! one pair at a time. Batch 1024: the batch split into chunks of `union::CHUNK` pairs run on a
//! rayon pool of t threads, as `union_batch` does (the native engine also splits each chunk into
//! tasks of `union::native::PAIRS_PER_TASK` pairs). Used by `benches/compare_union.py`.

use std::time::{Duration, Instant};

use rayon::prelude::*;
use union::{Engine, UnionModel};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let seconds: f64 = args.get(2).map_or(Ok(2.0), |s| s.parse())?;
    let chunk: usize = args.get(3).map_or(Ok(union::CHUNK), |s| s.parse())?;
    let engines = args.get(4).map_or("native,tract", |s| s.as_str());
    for name in engines.split(',') {
        let engine = match name {
            "native" => Engine::Native,
            "tract" => Engine::Tract,
            other => return Err(format!("unknown engine {other:?}: native or tract").into()),
        };
        let started = Instant::now();
        let model = match args.get(1) {
            Some(p) => UnionModel::from_file_with(p.as_ref(), engine)?,
            None => UnionModel::embedded_with(engine)?,
        };
        let load_s = started.elapsed().as_secs_f64();
        println!("{{\"engine\": \"{name}\", \"load_seconds\": {load_s:.4}}}");
        bench(&model, name, seconds, chunk)?;
    }
    Ok(())
}

fn bench(
    model: &UnionModel,
    name: &str,
    seconds: f64,
    chunk: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let k = model.contract().recipe.k;
    let inputs = |n: usize| {
        let mut a = Vec::with_capacity(n * k);
        let mut b = Vec::with_capacity(n * k);
        for i in 0..n {
            let shift = (i % 7) as f32 * 0.01;
            a.extend((1..=k).map(|j| j as f32 / k as f32 + shift));
            b.extend((1..=k).map(|j| (j as f32 / k as f32).sqrt() + shift));
        }
        (a, b)
    };
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        for batch in [1usize, 1024] {
            let (a, b) = inputs(batch);
            let run_once = || -> Result<(), union::UnionError> {
                if batch == 1 {
                    (0..threads)
                        .into_par_iter()
                        .try_for_each(|_| model.run_f32(&a, &b, 1).map(|_| ()))
                } else {
                    a.par_chunks(chunk * k)
                        .zip(b.par_chunks(chunk * k))
                        .try_for_each(|(ca, cb)| model.run_f32(ca, cb, ca.len() / k).map(|_| ()))
                }
            };
            let pairs_per_call = if batch == 1 { threads } else { batch };
            pool.install(|| -> Result<(), union::UnionError> {
                run_once()?; // warm up
                let t0 = Instant::now();
                let mut calls = 0usize;
                while t0.elapsed() < Duration::from_secs_f64(seconds) {
                    run_once()?;
                    calls += 1;
                }
                let dt = t0.elapsed().as_secs_f64();
                println!(
                    "{{\"engine\": \"{name}\", \"batch\": {batch}, \"threads\": {threads}, \
                     \"pairs_per_second\": {:.1}, \"seconds_per_call\": {:.3e}}}",
                    (calls * pairs_per_call) as f64 / dt,
                    dt / calls as f64
                );
                Ok(())
            })?;
        }
    }
    Ok(())
}
