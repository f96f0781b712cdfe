//! A fixed seed gives the same bytes whatever the thread count.

mod common;

use pathspace::film::output::write_exr;

#[test]
fn one_and_two_threads_write_identical_exr_bytes() {
    let scene = common::load(
        &common::repo_path("scenes/cornell-glass.xml"),
        &[("res", "64")],
    );
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for threads in [1usize, 2] {
        let film = common::render_spp(&scene, 8, 42, threads);
        let p = dir.path().join(format!("t{threads}.exr"));
        write_exr(&p, film.width, film.height, &film.image()).unwrap();
        files.push(std::fs::read(&p).unwrap());
    }
    assert!(files[0].len() > 1000);
    assert!(files[0] == files[1], "1-thread and 2-thread renders differ");
    // A different seed must change the image (the seed is really used).
    let a = common::render_spp(&scene, 8, 42, 2).image();
    let b = common::render_spp(&scene, 8, 43, 2).image();
    assert!(a != b);
}
