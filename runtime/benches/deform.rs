//! Benchmark (not a test): deform the default head and recompute its normals, one core.
//! Prints the median time a frame over repeated passes, for positions only and for positions
//! plus normals, cycling through varied parameter vectors. Target (DESIGN.md): ≤ 0.2 ms a frame.
//!
//! Run: `cargo bench -p talkinghead --bench deform`.

use std::time::Instant;

use talkinghead::Model;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let model = Model::default_head();
    let mut pose = model.rest_pose();
    // A cycle of parameter vectors over the valid ranges (deterministic).
    let n = model.parameters.len();
    let mut x: u64 = 7;
    let frames: Vec<Vec<f32>> = (0..64)
        .map(|_| {
            model
                .parameters
                .iter()
                .map(|p| {
                    x = x
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    let u = (x >> 40) as f32 / (1u64 << 24) as f32;
                    p.min + (p.max - p.min) * u
                })
                .collect()
        })
        .collect();
    assert!(frames.iter().all(|f| f.len() == n));
    let per_pass = 200;
    let run = |with_normals: bool, pose: &mut talkinghead::Pose| -> f64 {
        let mut passes = Vec::new();
        for _ in 0..31 {
            let start = Instant::now();
            for i in 0..per_pass {
                let f = &frames[i % frames.len()];
                if with_normals {
                    model.deform(f, pose);
                } else {
                    model.deform_positions(f, pose);
                }
            }
            passes.push(start.elapsed().as_secs_f64() * 1e3 / per_pass as f64);
        }
        median(passes)
    };
    let positions = run(false, &mut pose);
    let full = run(true, &mut pose);
    println!(
        "default head: {} vertices, {} triangles, {} displacement fields, {} joints",
        model.vertex_count(),
        model.triangle_count(),
        model.displacements.len(),
        model.joints.len()
    );
    println!("deform positions only:          median {positions:.4} ms/frame");
    println!("deform + normals (full frame):  median {full:.4} ms/frame   (target ≤ 0.2 ms; ratio {:.2} of target)", full / 0.2);
    std::hint::black_box(&pose);
}
