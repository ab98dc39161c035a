//! The real-time cycle allocates nothing after start-up: a counting global allocator
//! watches the thread that runs the cycle (prepare, tick with real device I/O, publish)
//! for 100,000 cycles with the virtual Allegro on the virtual CAN bus and the simulated
//! arm, and for 2,000 cycles with the virtual LEAP on its pseudo-terminal (each LEAP
//! cycle is a real ~1 ms bus round trip). Setpoints arrive through the shared-memory link
//! from the same thread, as a host would send them.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use hand_drivers::allegro::{AllegroConfig, AllegroDriver};
use hand_drivers::can::any::AnyCanBus;
use hand_drivers::can::virtual_bus::VirtualCanBus;
use hand_drivers::leap::{LeapConfig, LeapDriver};
use hand_drivers::serial::SerialTransport;
use hand_drivers::transport::Clock;
use hand_drivers::virtual_allegro::{VirtualAllegroConfig, VirtualAllegroServer};
use hand_drivers::virtual_leap::{VirtualLeapConfig, VirtualLeapServer};
use rt_controller::config::{HandKind, RtCellConfig};
use rt_controller::controller::Controller;
use rt_controller::cycle::Cycle;
use rt_controller::messages::{Pose, Setpoint, setpoint_flags};
use rt_controller::runtime::allegro_hand::AllegroHand;
use rt_controller::runtime::devices::{Arm, Hand};
use rt_controller::runtime::host_link::HostLink;
use rt_controller::runtime::leap_hand::LeapHand;
use rt_controller::runtime::rt_thread::{LinuxClock, monotonic_ns};
use rt_controller::runtime::shm::SharedLink;
use rt_controller::runtime::sim_arm::SimulatedArm;

std::thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static EVENTS: Cell<u64> = const { Cell::new(0) };
}

struct Counting;

// SAFETY: forwards to the system allocator; the thread-local cells are const-initialised
// plain data, so touching them never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            EVENTS.with(|e| e.set(e.get() + 1));
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if COUNTING.with(Cell::get) {
            EVENTS.with(|e| e.set(e.get() + 1));
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            EVENTS.with(|e| e.set(e.get() + 1));
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The cycle's clock: simulated time that the test moves one period per cycle, so every
/// device is commanded at its rate however fast the cycles run (the devices' own I/O is
/// real).
struct TickClock(Cell<u64>);

impl Clock for TickClock {
    fn now_ns(&self) -> u64 {
        self.0.get()
    }
}

/// Run `cycles` cycles, sending a setpoint every 100; returns the allocations and frees
/// made by this thread meanwhile.
fn count(
    cycle: &mut Cycle<'_, Arm, Hand>,
    host: &HostLink,
    start: &Pose,
    hand: &[f64; 16],
    cycles: u32,
    period_ns: u64,
) -> u64 {
    let clock = TickClock(Cell::new(monotonic_ns()));
    let mut deadline = clock.now_ns();
    // Real time is paced at 20 us per cycle, so the devices' real streams (the Allegro's
    // 333 Hz) keep arriving while the simulated clock runs 50x faster.
    let mut real = monotonic_ns();
    let mut run = |cycle: &mut Cycle<'_, Arm, Hand>, i: u32, deadline: &mut u64| {
        if i.is_multiple_of(100) {
            let phase = f64::from(i / 100 % 20) * 0.005;
            let mut tcp = *start;
            tcp.position_m[1] += phase;
            let setpoint = Setpoint {
                seq: u64::from(i),
                host_time_ns: *deadline,
                tcp,
                hand_rad: std::array::from_fn(|j| hand[j] + phase),
                stage: 1,
                flags: setpoint_flags::ARM | setpoint_flags::HAND,
            };
            host.send(setpoint).ok();
        }
        *deadline += period_ns;
        clock.0.set(*deadline);
        real += 20_000;
        while monotonic_ns() < real {
            std::hint::spin_loop();
        }
        cycle.run_once(&clock, *deadline);
        if i.is_multiple_of(64) {
            host.newest_state().unwrap();
        }
    };
    for i in 0..1000 {
        run(cycle, i, &mut deadline);
    }
    // The counter itself works: one allocation and one free are seen.
    COUNTING.with(|c| c.set(true));
    drop(std::hint::black_box(Box::new(7u64)));
    COUNTING.with(|c| c.set(false));
    assert_eq!(
        EVENTS.with(Cell::get),
        2,
        "the counting allocator sees this thread's allocations"
    );
    EVENTS.with(|e| e.set(0));
    COUNTING.with(|c| c.set(true));
    for i in 0..cycles {
        run(cycle, i, &mut deadline);
    }
    COUNTING.with(|c| c.set(false));
    EVENTS.with(Cell::get)
}

fn link(name: &str) -> SharedLink {
    let path = std::env::temp_dir().join(format!(
        "dexmulti-noalloc-{name}-{}.link",
        std::process::id()
    ));
    SharedLink::create(&path, 1).unwrap()
}

#[test]
fn allegro_cycle_allocates_nothing_over_100k_cycles() {
    let mut cell = RtCellConfig::default();
    cell.hand.kind = HandKind::Allegro;
    let bus = VirtualCanBus::new("can0");
    let _hand = VirtualAllegroServer::start(bus.attach().unwrap(), VirtualAllegroConfig::default())
        .unwrap();
    // Simulated time runs ~200x faster than the hand's real stream here: keep the
    // position watchdog out of the way (this test is about allocations).
    let config = AllegroConfig {
        watchdog_periods: 1_000_000,
        ..AllegroConfig::default()
    };
    let mut driver = AllegroDriver::new(AnyCanBus::Virtual(bus.attach().unwrap()), config).unwrap();
    let session = driver.start(&LinuxClock).unwrap();
    let shared = link("allegro");
    let host = HostLink::attach(shared.path()).unwrap();
    let start = cell.initial_pose();
    let hand0 = session.state.position_rad;
    let controller = Controller::new(cell.controller(), monotonic_ns(), &start, &hand0);
    let arm = Arm::Simulated(SimulatedArm::new(start, 0.02));
    let hand = Hand::Allegro(Box::new(AllegroHand::new(driver)));
    let mut cycle = Cycle::new(controller, arm, hand, shared.region(), 1_000_000, 3);
    let events = count(&mut cycle, &host, &start, &hand0, 100_000, 1_000_000);
    assert!(cycle.take_hand_error().is_none());
    let c = *cycle.controller().counters();
    println!(
        "100,000 cycles: {events} allocations/frees; {} setpoints accepted, {} hand measurements, {} hand errors",
        c.setpoints_accepted, c.hand_measurements, c.hand_errors
    );
    assert!(
        c.setpoints_accepted >= 900 && c.hand_measurements > 100,
        "{c:?}"
    );
    assert_eq!(events, 0, "the cycle must not allocate");
}

#[test]
fn leap_cycle_allocates_nothing() {
    let cell = RtCellConfig::default();
    let server = VirtualLeapServer::start(&VirtualLeapConfig::default(), None).unwrap();
    let port = SerialTransport::open(server.path(), 4_000_000).unwrap();
    let mut driver = LeapDriver::new(port, LeapConfig::default()).unwrap();
    let report = driver.bring_up().unwrap();
    let shared = link("leap");
    let host = HostLink::attach(shared.path()).unwrap();
    let start = cell.initial_pose();
    let hand0 = report.state.position_rad;
    let mut config = cell.controller();
    config.hand_period_ns = 1_000_000;
    let controller = Controller::new(config, monotonic_ns(), &start, &hand0);
    let arm = Arm::Simulated(SimulatedArm::new(start, 0.02));
    let hand = Hand::Leap(Box::new(LeapHand::new(driver)));
    let mut cycle = Cycle::new(controller, arm, hand, shared.region(), 1_000_000, 3);
    let events = count(&mut cycle, &host, &start, &hand0, 2_000, 1_000_000);
    let c = *cycle.controller().counters();
    println!(
        "2,000 LEAP cycles: {events} allocations/frees; {} hand measurements",
        c.hand_measurements
    );
    assert!(c.hand_measurements >= 2_000, "{c:?}");
    assert_eq!(events, 0, "the cycle must not allocate");
}
