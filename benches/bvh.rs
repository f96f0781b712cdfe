//! BVH benchmarks: closest-hit and occlusion throughput (rays/s, one thread) on a generated
//! ~1M-triangle mesh and on Mitsuba's Cornell box (`../shared/scenes/cbox/cbox.xml`, skipped
//! with a message if absent), for coherent rays (a pinhole camera's primary rays, one per pixel
//! centre of a 256×256 image, in scanline order) and incoherent rays (uniform random origins in
//! the scene bounds, uniform random directions, unbounded); plus BVH build time for 100k and 1M
//! triangles (the build is parallel: it uses rayon's global pool, i.e. every core).
//!
//! Run: `cargo bench --bench bvh` (about a minute and a half on 2 cores). Each group measures
//! for 3 s after a 1 s warm-up with 10 samples; pass a filter to run a subset, e.g.
//! `cargo bench --bench bvh -- incoherent`.
//!
//! On a shared machine wall time measures the other users too. `BVH_BENCH_CLOCK=thread-cpu`
//! times the (single-threaded) ray queries by the benchmark thread's CPU time instead
//! (`CLOCK_THREAD_CPUTIME_ID`): time the thread was not scheduled is not counted, though cache
//! pollution by other processes still is. The build group always uses wall time (it is parallel).

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use glam::{Mat4, Vec2, Vec3};
use pathspace::camera::{FovAxis, PerspectiveCamera};
use pathspace::geometry::bvh::Accel;
use pathspace::geometry::mesh::Mesh;
use pathspace::geometry::shape::{Geometry, Shape};
use pathspace::geometry::Ray;
use pathspace::scene::builder::{load_scene, LoadOptions};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

/// Image size of the coherent ray batch (one primary ray per pixel).
const RES: u32 = 256;
/// Size of the incoherent ray batch.
const N_INCOHERENT: usize = (RES * RES) as usize;
/// Cube-sphere resolutions: 12·n² triangles.
const N_100K: usize = 92; // 101,568 triangles
const N_1M: usize = 289; // 1,002,252 triangles

/// A closed "bumpy sphere": a cube whose six faces are n×n grids, projected onto the unit
/// sphere and displaced radially by a few sines. Seam vertices are computed from the same
/// integer grid coordinates on both faces, so they coincide bit for bit (the mesh is closed,
/// though vertices are duplicated along the seams).
fn bumpy_sphere(n: usize) -> Mesh {
    let mut positions = Vec::with_capacity(6 * (n + 1) * (n + 1));
    let mut indices = Vec::with_capacity(12 * n * n);
    let coord = |i: usize| (2 * i as i64 - n as i64) as f32 / n as f32;
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let base = positions.len() as u32;
            for j in 0..=n {
                for i in 0..=n {
                    let mut c = [0.0f32; 3];
                    c[axis] = sign;
                    c[(axis + 1) % 3] = coord(i);
                    c[(axis + 2) % 3] = coord(j);
                    let d = Vec3::from_array(c).normalize();
                    let r = 1.0
                        + 0.06 * (7.0 * d.x).sin() * (9.0 * d.y).sin() * (11.0 * d.z).sin()
                        + 0.015 * (37.0 * d.x + 23.0 * d.z).sin();
                    positions.push(d * r);
                }
            }
            let w = (n + 1) as u32;
            for j in 0..n as u32 {
                for i in 0..n as u32 {
                    let v00 = base + j * w + i;
                    let (v10, v01, v11) = (v00 + 1, v00 + w, v00 + w + 1);
                    indices.push([v00, v10, v11]);
                    indices.push([v00, v11, v01]);
                }
            }
        }
    }
    Mesh::new(positions, None, None, indices, Mat4::IDENTITY, false)
}

fn mesh_shapes(n: usize) -> Vec<Shape> {
    vec![Shape {
        geometry: Geometry::Mesh(bumpy_sphere(n)),
        bsdf: 0,
        emitter: None,
        interior: None,
        exterior: None,
    }]
}

fn triangle_count(shapes: &[Shape]) -> usize {
    shapes
        .iter()
        .map(|s| match &s.geometry {
            Geometry::Mesh(m) => m.indices.len(),
            _ => 1,
        })
        .sum()
}

/// Bounds of the shapes (meshes by their vertices, spheres and disks by their boxes).
fn bounds(shapes: &[Shape]) -> (Vec3, Vec3) {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for s in shapes {
        match &s.geometry {
            Geometry::Mesh(m) => {
                for &p in &m.positions {
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
            Geometry::Sphere(sp) => {
                lo = lo.min(sp.center - Vec3::splat(sp.radius));
                hi = hi.max(sp.center + Vec3::splat(sp.radius));
            }
            Geometry::Disk(d) => {
                let (a, b) = d.bounds();
                lo = lo.min(a);
                hi = hi.max(b);
            }
        }
    }
    (lo, hi)
}

/// Mitsuba's `lookat`: z = normalize(target − origin), x = normalize(cross(up, z)),
/// y = cross(z, x).
fn lookat(origin: Vec3, target: Vec3, up: Vec3) -> Mat4 {
    let z = (target - origin).normalize();
    let x = up.cross(z).normalize();
    let y = z.cross(x);
    Mat4::from_cols(
        x.extend(0.0),
        y.extend(0.0),
        z.extend(0.0),
        origin.extend(1.0),
    )
}

/// One primary ray per pixel centre, scanline order.
fn primary_rays(cam: &PerspectiveCamera) -> Vec<Ray> {
    let mut rays = Vec::with_capacity((cam.width * cam.height) as usize);
    for y in 0..cam.height {
        for x in 0..cam.width {
            rays.push(cam.generate_ray(Vec2::new(x as f32 + 0.5, y as f32 + 0.5)));
        }
    }
    rays
}

/// SplitMix64: a tiny deterministic generator, so the ray sets are the same on every run.
struct SplitMix(u64);

impl SplitMix {
    fn next_f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// Uniform origins in the box, uniform directions on the sphere, `t ∈ (0, ∞)`.
fn incoherent_rays(lo: Vec3, hi: Vec3, n: usize, seed: u64) -> Vec<Ray> {
    let mut rng = SplitMix(seed);
    (0..n)
        .map(|_| {
            let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let o = lo + (hi - lo) * u;
            let z = 1.0 - 2.0 * rng.next_f32();
            let phi = 2.0 * std::f32::consts::PI * rng.next_f32();
            let s = (1.0 - z * z).max(0.0).sqrt();
            Ray::new(o, Vec3::new(s * phi.cos(), s * phi.sin(), z))
        })
        .collect()
}

/// Wall time, or the calling thread's CPU time (`BVH_BENCH_CLOCK=thread-cpu`).
#[derive(Clone, Copy, Debug)]
enum Clock {
    Wall,
    ThreadCpu,
}

impl Clock {
    fn from_env() -> Clock {
        match std::env::var("BVH_BENCH_CLOCK").as_deref() {
            Ok("thread-cpu") => {
                println!("ray queries timed by thread CPU time (BVH_BENCH_CLOCK=thread-cpu)");
                Clock::ThreadCpu
            }
            Ok("wall") | Err(_) => Clock::Wall,
            Ok(other) => panic!("BVH_BENCH_CLOCK must be 'wall' or 'thread-cpu', got '{other}'"),
        }
    }

    fn thread_cpu_now() -> Duration {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant of the platform.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
        Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
    }
}

impl Measurement for Clock {
    type Intermediate = (std::time::Instant, Duration);
    type Value = Duration;

    fn start(&self) -> Self::Intermediate {
        match self {
            Clock::Wall => (std::time::Instant::now(), Duration::ZERO),
            Clock::ThreadCpu => (std::time::Instant::now(), Clock::thread_cpu_now()),
        }
    }
    fn end(&self, (wall, cpu): Self::Intermediate) -> Duration {
        match self {
            Clock::Wall => wall.elapsed(),
            Clock::ThreadCpu => Clock::thread_cpu_now().saturating_sub(cpu),
        }
    }
    fn add(&self, a: &Duration, b: &Duration) -> Duration {
        *a + *b
    }
    fn zero(&self) -> Duration {
        Duration::ZERO
    }
    fn to_f64(&self, v: &Duration) -> f64 {
        v.as_nanos() as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        static WALL: WallTime = WallTime;
        WALL.formatter()
    }
}

fn configure<M: Measurement>(g: &mut criterion::BenchmarkGroup<'_, M>) {
    // Flat sampling: every sample runs the same number of iterations, so a slow group (a 1M
    // build, 1M-triangle closest hits on a busy machine) still finishes near its 3 s.
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .sampling_mode(SamplingMode::Flat);
}

/// Closest-hit and occlusion throughput of `accel` on the two ray sets.
fn bench_queries(
    c: &mut Criterion<Clock>,
    name: &str,
    accel: &Accel,
    coherent: &[Ray],
    random: &[Ray],
) {
    for (kind, rays) in [("coherent", coherent), ("incoherent", random)] {
        let hits = rays.iter().filter(|r| accel.intersect(r).is_some()).count();
        let occl = rays.iter().filter(|r| accel.occluded(r)).count();
        assert_eq!(hits, occl, "closest-hit and occlusion queries disagree");
        println!(
            "{name}/{kind}: {} rays, {:.1}% hit",
            rays.len(),
            100.0 * hits as f64 / rays.len() as f64
        );
        let mut g = c.benchmark_group(format!("{name}/{kind}"));
        configure(&mut g);
        g.throughput(Throughput::Elements(rays.len() as u64));
        g.bench_function("closest_hit", |b| {
            b.iter(|| {
                let mut sum = 0.0f32;
                for r in rays {
                    if let Some(h) = accel.intersect(black_box(r)) {
                        sum += h.t;
                    }
                }
                sum
            })
        });
        g.bench_function("occluded", |b| {
            b.iter(|| rays.iter().filter(|r| accel.occluded(black_box(r))).count())
        });
        g.finish();
    }
}

fn bench_build(c: &mut Criterion) {
    let mut g = c.benchmark_group("bvh_build");
    configure(&mut g);
    for (label, n) in [("100k_tris", N_100K), ("1M_tris", N_1M)] {
        let shapes = mesh_shapes(n);
        g.throughput(Throughput::Elements(triangle_count(&shapes) as u64));
        g.bench_function(label, |b| b.iter_with_large_drop(|| Accel::build(&shapes)));
    }
    g.finish();
}

fn bench_mesh(c: &mut Criterion<Clock>) {
    let shapes = mesh_shapes(N_1M);
    let accel = Accel::build(&shapes);
    println!(
        "mesh_1M: bumpy cube-sphere, {} triangles, BVH built in {:.2} s",
        triangle_count(&shapes),
        accel.build_seconds
    );
    let cam = PerspectiveCamera::new(
        lookat(Vec3::new(0.3, 0.4, -3.5), Vec3::ZERO, Vec3::Y),
        40.0,
        FovAxis::X,
        RES,
        RES,
        0.01,
        1e4,
    );
    let coherent = primary_rays(&cam);
    let (lo, hi) = bounds(&shapes);
    let random = incoherent_rays(lo, hi, N_INCOHERENT, 1);
    bench_queries(c, "mesh_1M", &accel, &coherent, &random);
}

fn bench_cbox(c: &mut Criterion<Clock>) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes/cbox/cbox.xml");
    if !path.exists() {
        println!(
            "skipping the cbox benchmarks: {} does not exist",
            path.display()
        );
        return;
    }
    let defines = vec![("res".to_string(), RES.to_string())];
    let scene = match load_scene(
        &path,
        &LoadOptions {
            defines,
            ..Default::default()
        },
    ) {
        Ok(s) => s,
        Err(e) => {
            println!("skipping the cbox benchmarks: {e}");
            return;
        }
    };
    println!(
        "cbox: {} shapes, {} triangles",
        scene.shapes.len(),
        triangle_count(&scene.shapes)
    );
    let coherent = primary_rays(&scene.camera);
    let (lo, hi) = bounds(&scene.shapes);
    let random = incoherent_rays(lo, hi, N_INCOHERENT, 2);
    bench_queries(c, "cbox", &scene.accel, &coherent, &random);
}

criterion_group! {
    name = queries;
    config = Criterion::default().with_measurement(Clock::from_env());
    targets = bench_mesh, bench_cbox
}
criterion_group!(build, bench_build);
criterion_main!(queries, build);
