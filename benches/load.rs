//! Scene loading throughput: parsing plus BVH build, per million triangles, for a generated
//! binary PLY of about 2 M triangles and for the largest shared scene. Prints a table.
//! Run: `cargo bench --bench load`.

use pathspace::scene::builder::{load_scene, LoadOptions};
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// Writes a binary little-endian PLY height field with `n`×`n` vertices (2(n−1)² triangles).
fn write_ply(path: &Path, n: usize) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let tris = 2 * (n - 1) * (n - 1);
    write!(
        f,
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {tris}\nproperty list uchar int vertex_indices\nend_header\n",
        n * n
    )
    .unwrap();
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (i as f32 / n as f32, j as f32 / n as f32);
            let z = 0.05 * ((x * 40.0).sin() * (y * 37.0).cos());
            for v in [x, y, z] {
                f.write_all(&v.to_le_bytes()).unwrap();
            }
        }
    }
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as i32;
            for t in [
                [a, a + 1, a + n as i32 + 1],
                [a, a + n as i32 + 1, a + n as i32],
            ] {
                f.write_all(&[3u8]).unwrap();
                for k in t {
                    f.write_all(&k.to_le_bytes()).unwrap();
                }
            }
        }
    }
}

fn scene_around(ply: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film></sensor>
    <shape type="ply"><string name="filename" value="{ply}"/></shape>
</scene>"#
    )
}

fn time_load(path: &Path, runs: usize) -> (f64, f64, usize) {
    let mut best = f64::INFINITY;
    let mut bvh = 0.0;
    let mut tris = 0;
    for _ in 0..runs {
        let t = Instant::now();
        let scene = load_scene(path, &LoadOptions::default()).expect("load");
        let dt = t.elapsed().as_secs_f64();
        if dt < best {
            best = dt;
            bvh = scene.accel.build_seconds;
        }
        tris = scene
            .shapes
            .iter()
            .map(|s| match &s.geometry {
                pathspace::geometry::shape::Geometry::Mesh(m) => m.indices.len(),
                _ => 1,
            })
            .sum();
    }
    (best, bvh, tris)
}

fn main() {
    let dir = tempfile::tempdir().unwrap();
    let ply = dir.path().join("grid.ply");
    write_ply(&ply, 1001);
    let xml = dir.path().join("grid.xml");
    std::fs::write(&xml, scene_around("grid.ply")).unwrap();
    println!("| scene | triangles | load (s) | of which BVH (s) | s per M triangles |");
    println!("|---|---:|---:|---:|---:|");
    let (t, b, n) = time_load(&xml, 3);
    println!(
        "| generated binary PLY | {n} | {t:.3} | {b:.3} | {:.3} |",
        t / (n as f64 / 1e6)
    );
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes");
    for s in ["veach-bidir/scene.xml", "cbox/cbox.xml"] {
        let p = shared.join(s);
        if p.exists() {
            let (t, b, n) = time_load(&p, 3);
            println!(
                "| {s} | {n} | {t:.3} | {b:.3} | {:.3} |",
                t / (n.max(1) as f64 / 1e6)
            );
        } else {
            println!("| {s} | skipped: ../shared not found | | | |");
        }
    }
}
