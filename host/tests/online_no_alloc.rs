//! Heap use of the online loop, watched by a counting global allocator on the calling
//! thread: the EKF and the whole `ObjectEstimator::update` allocate nothing; a planner
//! step allocates only inside clarabel's solve (the reference measured one allocation per
//! solve), never in the planner's own code; a warm denoising pipeline allocates little
//! more than its output.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

mod synthetic_clouds;

use dexmulti::estimation::{CloudMeasurement, EstimationConfig, ObjectEstimator};
use dexmulti::perception::config::PerceptionConfig;
use dexmulti::perception::pipeline::DenoisePipeline;
use dexmulti::planning::{Planner, PlanningConfig, Sphere};
use dexmulti::rng::Rng;
use rt_controller::config::ArmSection;
use rt_controller::messages::Pose;
use rt_controller::xarm::kinematics::HOME_RAD;
use synthetic_clouds::shapes;

std::thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    static BYTES: Cell<u64> = const { Cell::new(0) };
}

struct Counting;

fn note(bytes: usize) {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        BYTES.with(|b| b.set(b.get() + bytes as u64));
    }
}

// SAFETY: forwards every call to the system allocator unchanged; the thread-local cells
// are const-initialised plain data, so touching them never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        // SAFETY: the caller's contract is passed on as is.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract is passed on as is.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size);
        // SAFETY: the caller's contract is passed on as is.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn counted<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let (r, n, _) = counted_bytes(f);
    (r, n)
}

/// `f`'s result, allocations (reallocations included) and bytes requested by them.
fn counted_bytes<R>(f: impl FnOnce() -> R) -> (R, u64, u64) {
    ALLOCATIONS.with(|a| a.set(0));
    BYTES.with(|b| b.set(0));
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, ALLOCATIONS.with(Cell::get), BYTES.with(Cell::get))
}

#[test]
fn the_estimator_allocates_nothing() {
    let mut e = ObjectEstimator::new(&EstimationConfig::default()).unwrap();
    let m = |k: u32| CloudMeasurement {
        centroid_m: [0.5 + 0.001 * f64::from(k), 0.0, 0.05],
        yaw_rad: 0.3 + 0.01 * f64::from(k % 7),
        anisotropy: if k % 200 < 100 { 0.4 } else { 0.02 },
    };
    e.update(&m(0), 0.0).unwrap();
    let (_, n) = counted(|| {
        for k in 1..10_000u32 {
            e.update(&m(k), f64::from(k) / 30.0).unwrap();
        }
    });
    assert_eq!(n, 0, "{n} allocations in 10,000 estimator updates");
}

#[test]
fn a_planner_step_allocates_only_in_the_solver() {
    let mut p = Planner::new(&PlanningConfig::default(), &ArmSection::default()).unwrap();
    let obstacles = [
        Sphere {
            centre_m: [0.5, 0.1, 0.08],
            radius_m: 0.05,
        },
        Sphere {
            centre_m: [0.45, -0.12, 0.1],
            radius_m: 0.05,
        },
    ];
    let target = Pose {
        position_m: [0.5, 0.0, 0.3],
        orientation_wxyz: [0.0, 1.0, 0.0, 0.0],
    };
    let mut q = HOME_RAD;
    for _ in 0..3 {
        q = p.step(&q, &target, &obstacles).unwrap().joints_rad;
    }
    let steps = 50;
    let (_, n) = counted(|| {
        for _ in 0..steps {
            q = p.step(&q, &target, &obstacles).unwrap().joints_rad;
        }
    });
    println!(
        "planner: {} allocations per step (all in clarabel's solve)",
        n as f64 / steps as f64
    );
    assert!(n <= 2 * steps, "{n} allocations in {steps} steps");
}

/// Per frame, the pipeline used to allocate and free buffers of a few hundred kilobytes
/// (the cropped indices, the downsampled cloud, each stage's output); the allocator then
/// gave that memory back to the system and faulted it in again, up to a tenth of the
/// pipeline's time in the bench. Warm, a frame now allocates its output and two small
/// vectors (the radius search's row offsets, the cluster sizes): three allocations,
/// against 196,608 bytes for one 8192-point cloud.
#[test]
fn a_warm_denoise_pipeline_allocates_little_more_than_its_output() {
    let mut rng = Rng::seed_from_u64(61);
    // A dense object (the radius stages run on the statistical filter's grid: its cells
    // of 4.1 mm are below the radius's 5.8 mm) and a sparser one (7.2 mm: they build their
    // own), each with outliers in the workspace.
    for (n, dims) in [(30_000, [0.04, 0.04, 0.06]), (20_000, [0.08, 0.06, 0.12])] {
        let mut cloud = shapes::box_surface(&mut rng, n, [0.5, 0.0, 0.0], dims, 0.4, 0.0008);
        for _ in 0..300 {
            let u = [rng.next_f64(), rng.next_f64(), rng.next_f64()];
            cloud.push([0.3 + 0.4 * u[0], -0.2 + 0.4 * u[1], 0.3 * u[2]]);
        }
        let mut pipe = DenoisePipeline::new(&PerceptionConfig::default()).unwrap();
        let first = pipe.run(&cloud, None).unwrap();
        assert_eq!(first.points.len(), 512);
        pipe.run(&cloud, None).unwrap();
        let (out, count, bytes) = counted_bytes(|| pipe.run(&cloud, None).unwrap());
        assert_eq!(
            out.points, first.points,
            "the same frame gives the same output"
        );
        let output = (out.points.len() * std::mem::size_of::<[f64; 3]>()) as u64;
        println!("pipeline ({n} points): {count} allocations, {bytes} bytes, output {output}");
        assert!(
            bytes <= output + 2048 && count <= 3,
            "{count} allocations of {bytes} bytes in a warm frame (output {output} bytes)"
        );
    }
}
