//! The rover simulator: kinematics and sensors, world files, and runs end
//! to end with the compiled network.

use nalgebra::Point2;
use ranc::exec::Plant;
use ranc::sim::plant::RoverPlant;
use ranc::sim::world::{bearing_right, Rock, World, ROVER_RADIUS};
use ranc::spec::{check_text, CheckOptions};
use std::f64::consts::PI;

fn rover_model() -> ranc::Model {
    let text = std::fs::read_to_string("specs/rover.bnet").unwrap();
    check_text("specs/rover.bnet", &text, &CheckOptions::default())
        .model
        .unwrap()
}

fn open_world(rocks: Vec<Rock>, heading: f64) -> World {
    World {
        width: 20.0,
        height: 20.0,
        rocks,
        object: Point2::new(15.0, 10.0),
        goal: Point2::new(15.0, 15.0),
        start: Point2::new(10.0, 10.0),
        start_heading: heading,
    }
}

/// An open world with one rock the map does not know, 1.5 m ahead of the start (facing +x).
fn rock_ahead() -> World {
    let rock = Rock {
        center: Point2::new(11.5, 10.0),
        radius: 0.5,
        known: false,
    };
    open_world(vec![rock], 0.0)
}

#[test]
fn bearings_are_positive_to_the_right() {
    let p = Point2::new(0.0, 0.0);
    // Facing +x: a target at -y is to the right.
    assert!(bearing_right(p, 0.0, Point2::new(1.0, -1.0)) > 0.0);
    assert!(bearing_right(p, 0.0, Point2::new(1.0, 1.0)) < 0.0);
    assert!(bearing_right(p, 0.0, Point2::new(1.0, 0.0)).abs() < 1e-12);
    assert!((bearing_right(p, PI / 2.0, Point2::new(0.0, -1.0)).abs() - PI).abs() < 1e-12);
}

#[test]
fn touch_encodes_front_and_rear_contacts() {
    let model = rover_model();
    let touch = model.sensor_by_name("touch").unwrap().idx();
    let gap = ROVER_RADIUS + 0.5 + 0.01;
    // A rock straight ahead: a front sensor.
    let ahead = open_world(
        vec![Rock {
            center: Point2::new(10.0 + gap, 10.0),
            radius: 0.5,
            known: false,
        }],
        0.0,
    );
    let mut plant = RoverPlant::new(&ahead, &model).unwrap();
    let t = plant.observe()[touch];
    assert!((1..=4).contains(&t), "{t}");
    // The same rock behind the rover: a rear sensor.
    let behind = open_world(
        vec![Rock {
            center: Point2::new(10.0 - gap, 10.0),
            radius: 0.5,
            known: false,
        }],
        0.0,
    );
    let mut plant = RoverPlant::new(&behind, &model).unwrap();
    let t = plant.observe()[touch];
    assert!((5..=8).contains(&t), "{t}");
    // Nothing near: no contact.
    let empty = open_world(vec![], 0.0);
    let mut plant = RoverPlant::new(&empty, &model).unwrap();
    assert_eq!(plant.observe()[touch], 0);
}

#[test]
fn the_tolerance_band_reads_small_bearings_as_zero() {
    let model = rover_model();
    let oh = model.sensor_by_name("obj_heading").unwrap().idx();
    // The object at (15, 10) from (10, 10): facing it 3 degrees off reads
    // 0; 6 degrees off reads a sign.
    // Heading 6 degrees to the left of the object puts it to the right (+).
    for (deg, want) in [(3.0f64, 1u32), (-3.0, 1), (6.0, 2), (-6.0, 0)] {
        let w = open_world(vec![], deg.to_radians());
        let mut plant = RoverPlant::new(&w, &model).unwrap();
        assert_eq!(plant.observe()[oh], want, "{deg} degrees");
    }
}

#[test]
fn moving_into_a_rock_stops_at_contact_and_invalidates_the_plan() {
    let model = rover_model();
    let w = rock_ahead();
    let mut plant = RoverPlant::new(&w, &model).unwrap();
    let mf = model.action_by_name("move_forward").unwrap();
    for _ in 0..30 {
        plant.apply(mf);
    }
    let d = plant.observe();
    let s = |n: &str| d[model.sensor_by_name(n).unwrap().idx()];
    assert!((1..=4).contains(&s("touch")));
    assert_eq!(s("path_clear"), 0);
    assert_eq!(s("map_updated"), 0);
    assert!(
        (plant.pos.x - (11.5 - 0.5 - ROVER_RADIUS)).abs() < 0.03,
        "{}",
        plant.pos.x
    );
    assert_eq!(plant.log.collisions, 1);
}

#[test]
fn generated_rocks_leave_the_rover_room_to_touch_one_thing_at_a_time() {
    let p = ranc::sim::world::GenParams::default();
    let mut n_rocks = 0;
    for seed in 1..=100 {
        let w = World::generate(seed, &p);
        n_rocks += w.rocks.len();
        for (i, a) in w.rocks.iter().enumerate() {
            let off_wall = a
                .center
                .x
                .min(a.center.y)
                .min(w.width - a.center.x)
                .min(w.height - a.center.y)
                - a.radius;
            assert!(off_wall >= p.min_gap, "world {seed}: rock {i} {off_wall} m off a wall");
            for (j, b) in w.rocks.iter().enumerate().skip(i + 1) {
                let gap = (a.center - b.center).norm() - a.radius - b.radius;
                assert!(gap >= p.min_gap, "world {seed}: rocks {i} and {j} only {gap} m apart");
            }
        }
    }
    // The spacing still leaves the terrain rocky: most worlds place all 30.
    assert!(n_rocks > 100 * 28, "{n_rocks} rocks in 100 worlds");
}

/// The spacing is what keeps a back-off from ending in another contact: backing off a front contact
/// and pulling away from a rear one, from random starts touching a rock, on the generated worlds
/// and on worlds whose rocks may overlap (`min_gap` 0, the worlds before session 18).
#[test]
fn backing_off_a_contact_meets_another_only_in_a_corner_on_spaced_worlds() {
    let model = rover_model();
    let touch = model.sensor_by_name("touch").unwrap().idx();
    let forward = model.action_by_name("move_forward").unwrap();
    let back = model.action_by_name("move_backward").unwrap();
    let flips = |min_gap: f64| {
        let params = ranc::sim::world::GenParams {
            min_gap,
            ..Default::default()
        };
        let mut rng = ranc::rng::Rng::new(7);
        let (mut starts, mut flips, mut off_corner) = (0, 0, 0);
        for seed in 1..1500u64 {
            let world = World::generate(seed, &params);
            let start = ranc::sim::explore::random_start(&world, &mut rng);
            let mut plant = RoverPlant::with_start(&world, &model, &start).unwrap();
            if plant.observe()[touch] == 0 {
                continue;
            }
            starts += 1;
            for _ in 0..20 {
                let before = plant.observe()[touch];
                if before == 0 {
                    break;
                }
                plant.apply(if before <= 4 { back } else { forward });
                let after = plant.observe()[touch];
                if after != 0 && (before <= 4) != (after <= 4) {
                    flips += 1;
                    let p = plant.pos;
                    let near_wall = |d: f64| d < ROVER_RADIUS + 0.05;
                    let corner = (near_wall(p.x) || near_wall(world.width - p.x))
                        && (near_wall(p.y) || near_wall(world.height - p.y));
                    off_corner += usize::from(!corner);
                }
            }
        }
        (starts, flips, off_corner)
    };
    let (starts, spaced, off_corner) = flips(0.7);
    assert!(starts > 400, "{starts} starts touching something");
    assert_eq!(
        off_corner, 0,
        "on spaced worlds only a corner holds two contacts at once"
    );
    assert!(spaced * 50 < starts, "{spaced} flips from {starts} contact starts");
    let (starts_overlapping, overlapping, _) = flips(0.0);
    assert!(
        overlapping * 10 > starts_overlapping,
        "rocks that may overlap make wedges: {overlapping} flips from {starts_overlapping} starts"
    );
}

#[test]
fn world_files_round_trip_and_bad_ones_are_refused() {
    let w = World::generate(42, &Default::default());
    let again = World::from_toml(&w.to_toml()).unwrap();
    assert_eq!(w, again);
    // The same seed gives the same world.
    assert_eq!(World::generate(42, &Default::default()), w);
    assert_ne!(World::generate(43, &Default::default()), w);
    let base =
        "size = [10.0, 10.0]\nobject = [2.0, 8.0]\ngoal = [8.0, 2.0]\n[start]\nx = 2.0\ny = 2.0\nheading = 0.0\n";
    assert!(World::from_toml(base).is_ok());
    let e = World::from_toml(&base.replace("heading = 0.0", "heading = 0.0\ncolour = 1"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field"), "{e}");
    let e = World::from_toml(&format!("{base}[[rocks]]\nx = 8.0\ny = 2.0\nr = 1.0\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("covers the goal"), "{e}");
    let walled = format!("{base}[[rocks]]\nx = 2.0\ny = 8.0\nr = 0.01\n");
    assert!(World::from_toml(&walled)
        .unwrap_err()
        .to_string()
        .contains("covers the object"));
    let mut ring = base.to_string();
    for k in 0..16 {
        let a = k as f64 * PI / 8.0;
        ring.push_str(&format!(
            "[[rocks]]\nx = {}\ny = {}\nr = 0.5\n",
            2.0 + 1.6 * a.cos(),
            8.0 + 1.6 * a.sin()
        ));
    }
    let e = World::from_toml(&ring).unwrap_err().to_string();
    assert!(e.contains("cannot be reached"), "{e}");
    assert!(World::from_toml("size = [").is_err());
}

#[test]
fn a_spec_with_a_sensor_the_rover_lacks_is_refused() {
    let text = "spec x\nsensor sonar: bool\ngoal sonar\naction turn_right { when !sonar then sonar }\n";
    let model = check_text("x.bnet", text, &CheckOptions::default()).model.unwrap();
    let w = World::generate(1, &Default::default());
    let e = RoverPlant::new(&w, &model).err().unwrap().to_string();
    assert!(e.contains("no sensor `sonar`"), "{e}");
}

#[test]
fn the_compiled_network_fetches_and_carries_on_a_fixed_world() {
    let model = rover_model();
    let c = ranc::compile::compile(&model, &Default::default()).ok().unwrap();
    let text = std::fs::read_to_string("specs/worlds/corridor.toml").unwrap();
    let w = World::from_toml(&text).unwrap();
    let r = ranc::sim::simulate(&model, &c.ran, &w, 20_000, true).unwrap();
    assert_eq!(r.summary.outcome, ranc::exec::Outcome::Success);
    assert!(r.summary.collisions >= 1, "the corridor has an unknown rock on the way");
    assert_eq!(r.summary.unpredicted, 0);
    // Deterministic: the same world gives the same run.
    let r2 = ranc::sim::simulate(&model, &c.ran, &w, 20_000, true).unwrap();
    assert_eq!(r.run.trace, r2.run.trace);
    // Without planning the rover does not get through.
    let mut baseline = c.ran.clone();
    baseline
        .behaviours
        .retain(|b| !ranc::sim::DESIGNER_ACTIONS.contains(&model.action(b.action).name.as_str()));
    let b = ranc::sim::simulate(&model, &baseline, &w, 5_000, false).unwrap();
    assert_ne!(b.summary.outcome, ranc::exec::Outcome::Success);
    // It drives into the rock, backs off and drives into it again: the livelock alarm stops it,
    // and the run says on which loop.
    assert_eq!(b.summary.outcome, ranc::exec::Outcome::Livelock);
    let touch = model.sensor_by_name("touch").unwrap();
    let name = |&(_, k): &(u64, usize)| model.action(baseline.behaviours[k].action).name.clone();
    let steps: Vec<String> = b.run.livelock_loop.iter().map(name).collect();
    assert!(steps.contains(&"move_forward".to_string()), "{steps:?}");
    assert!(
        b.run.livelock_loop.iter().any(|&(s, _)| model.digit(s, touch) != 0),
        "the loop touches the rock: {steps:?}"
    );
    assert!(r.run.livelock_loop.is_empty());
}

/// A run of the rover in `world` with adaptation as `ranc simulate --adapt`
/// sets it up, and the adaptations it made.
fn adaptive_run(
    model: &ranc::Model,
    ran: &ranc::ran::Ran,
    world: &World,
    fault: Option<ranc::sim::plant::Fault>,
    faults: &[ranc::sim::fault::FaultSpec],
    seed: u64,
) -> (ranc::sim::SimRun, Vec<ranc::adapt::Adaptation>) {
    let opts = ranc::sim::SimOptions {
        max_ticks: ranc::sim::DEFAULT_MAX_TICKS,
        keep_trace: false,
        fault,
        faults: faults.to_vec(),
    };
    let mut adapter = ranc::adapt::Adapter::new(&ranc::adapt::AdaptOptions {
        seed,
        designer_actions: ranc::sim::DESIGNER_ACTIONS.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    });
    let r = ranc::sim::simulate_with(model, ran, world, &opts, Some(&mut adapter)).unwrap();
    (r, adapter.log)
}

fn adapt_runs(
    fault: Option<ranc::sim::plant::Fault>,
    n: u64,
) -> Vec<(ranc::sim::SimRun, Vec<ranc::adapt::Adaptation>)> {
    use rayon::prelude::*;
    let model = rover_model();
    let ran = ranc::compile::compile(&model, &Default::default())
        .expect("compiles")
        .ran;
    (1..=n)
        .into_par_iter()
        .map(|seed| {
            adaptive_run(
                &model,
                &ran,
                &World::generate(seed, &Default::default()),
                fault,
                &[],
                seed,
            )
        })
        .collect()
}

/// The monitor's tolerance: one unpredicted transition is noise, so 1000
/// fault-free missions raise no alarm (the simulator shows about one odd
/// transition per thousand missions).
#[test]
fn no_alarm_over_1000_fault_free_runs() {
    let runs = adapt_runs(None, 1000);
    let alarms: Vec<String> = runs
        .iter()
        .flat_map(|(_, adaptations)| {
            adaptations
                .iter()
                .map(|a| format!("{} at {}: {}", a.action, a.tick, a.contradiction))
        })
        .collect();
    assert!(alarms.is_empty(), "{alarms:#?}");
    let ok = runs
        .iter()
        .filter(|(r, _)| r.summary.outcome == ranc::exec::Outcome::Success)
        .count();
    assert!(ok >= 980, "{ok}");
    // The spec's progress claims hold in the simulator, and nothing livelocks.
    let livelocks = runs
        .iter()
        .filter(|(r, _)| r.summary.outcome == ranc::exec::Outcome::Livelock)
        .count();
    assert_eq!(livelocks, 0);
    let checked: u64 = runs.iter().map(|(r, _)| r.summary.magnitude_checked).sum();
    let contradicted: Vec<_> = runs
        .iter()
        .flat_map(|(r, _)| r.summary.magnitude_per_rule.iter())
        .collect();
    assert!(checked > 10_000, "{checked}");
    assert!(contradicted.is_empty(), "{contradicted:#?}");
}

/// Driving at half speed changes no abstract transition: no alarm.
#[test]
fn no_alarm_when_only_the_speed_changes() {
    let fault = "slow-drive@100".parse().ok();
    let runs = adapt_runs(fault, 200);
    assert_eq!(runs.iter().map(|(_, a)| a.len()).sum::<usize>(), 0);
}

/// Reversed turns defeat the fixed network; with adaptation the rover finds that each turn now
/// runs the other's motion, swaps their rules, relabels the network (no exploration, no compile)
/// and gets there: 100 worlds (the rates over 500 are in docs/adaptation.md).
#[test]
fn reversed_turns_are_repaired_by_a_swap_and_the_mission_completes() {
    use rayon::prelude::*;
    let model = rover_model();
    let ran = ranc::compile::compile(&model, &Default::default())
        .expect("compiles")
        .ran;
    let fault = "reverse-turn@200".parse().ok();
    type Adapted = (ranc::sim::SimRun, Vec<ranc::adapt::Adaptation>);
    let runs: Vec<(ranc::sim::SimRun, Adapted)> = (1..=100u64)
        .into_par_iter()
        .map(|seed| {
            let world = World::generate(seed, &Default::default());
            let opts = ranc::sim::SimOptions {
                max_ticks: ranc::sim::DEFAULT_MAX_TICKS,
                keep_trace: false,
                fault,
                faults: Vec::new(),
            };
            let fixed = ranc::sim::simulate_with(&model, &ran, &world, &opts, None).unwrap();
            (fixed, adaptive_run(&model, &ran, &world, fault, &[], seed))
        })
        .collect();
    let ok = |r: &ranc::sim::SimRun| r.summary.outcome == ranc::exec::Outcome::Success;
    let fixed_ok = runs.iter().filter(|(f, _)| ok(f)).count();
    assert!(fixed_ok <= 2, "the fixed network fails: {fixed_ok} of 100 succeed");
    let adapted: Vec<&Adapted> = runs.iter().map(|(_, a)| a).filter(|a| ok(&a.0)).collect();
    assert!(adapted.len() >= 95, "{} of 100", adapted.len());
    let a = &adapted[0].1[0];
    assert!(
        a.action.contains("turn_right") && a.action.contains("turn_left"),
        "{}",
        a.action
    );
    assert!(
        a.repair.as_deref().is_some_and(|r| r.contains("swapped")),
        "{:?}",
        a.repair
    );
    assert_eq!(a.exploration_ticks, 0, "a repair explores nothing");
    // The other candidates were ruled out, each by a transition.
    assert!(
        a.ruled_out
            .iter()
            .any(|r| r.contains("move_forward's motion: ruled out by")),
        "{:?}",
        a.ruled_out
    );
    assert!(!a.rules_before.is_empty() && !a.rules_after.is_empty());
    assert!(
        !adapted[0].0.log.adapted.is_empty(),
        "the picture marks where it adapted"
    );
}

/// Swapped drive directions, from a fault file: `move_forward` backs up and `move_backward`
/// drives on. The rover's `move_backward` has rules only at a front contact, so the transitions
/// alone cannot show that `move_forward` runs its motion; a probe (one run of the candidate where
/// the alarmed action's rules predict something) confirms the swap before it is made. 100 worlds
/// (the rates over 500 are in docs/adaptation.md).
#[test]
fn swapped_drive_directions_are_repaired_after_a_probe() {
    use rayon::prelude::*;
    let model = rover_model();
    let ran = ranc::compile::compile(&model, &Default::default())
        .expect("compiles")
        .ran;
    let text = "[[fault]]\ntick = 200\naction = \"move_forward\"\nbehaves_as = \"move_backward\"\n\n\
                [[fault]]\ntick = 200\naction = \"move_backward\"\nbehaves_as = \"move_forward\"\n";
    let faults = ranc::sim::plant::parse_fault_file("swap.toml", text).expect("a valid fault file");
    let runs: Vec<_> = (1..=100u64)
        .into_par_iter()
        .map(|seed| {
            adaptive_run(
                &model,
                &ran,
                &World::generate(seed, &Default::default()),
                None,
                &faults,
                seed,
            )
        })
        .collect();
    let ok: Vec<_> = runs
        .iter()
        .filter(|(r, _)| r.summary.outcome == ranc::exec::Outcome::Success)
        .collect();
    assert!(ok.len() >= 90, "{} of 100", ok.len());
    let probed = runs
        .iter()
        .flat_map(|(_, a)| a.iter())
        .filter(|a| {
            a.repair
                .as_deref()
                .is_some_and(|r| r.contains("move_forward runs move_backward's motion") && r.contains("a probe"))
        })
        .count();
    assert!(probed >= 90, "{probed} probed swaps in 100 runs");
}

/// A contact makes the map stale only when it can teach the map something: a rock not on it, or
/// one whose clearance can still widen. Hitting the same rock again and again, `write_obstacle`
/// shrinks `map_lessons_left` each time until the clearance is used up; the next contact leaves
/// `map_updated` as it was, and so does running into a wall. (The designer's `dec
/// map_lessons_left` then holds wherever `write_obstacle` applies.)
#[test]
fn a_contact_that_teaches_the_map_nothing_leaves_it_written() {
    let model = rover_model();
    let act = |n: &str| model.action_by_name(n).unwrap();
    let sensor = |plant: &mut RoverPlant, n: &str| plant.observe()[model.sensor_by_name(n).unwrap().idx()];
    let w = rock_ahead();
    let mut plant = RoverPlant::new(&w, &model).unwrap();
    let mut stale = Vec::new();
    let mut lessons = vec![plant.measure("map_lessons_left").unwrap()];
    for _ in 0..8 {
        for _ in 0..60 {
            if sensor(&mut plant, "touch") != 0 {
                break;
            }
            plant.apply(act("move_forward"));
        }
        assert!((1..=4).contains(&sensor(&mut plant, "touch")));
        stale.push(sensor(&mut plant, "map_updated") == 0);
        for _ in 0..60 {
            if sensor(&mut plant, "touch") == 0 {
                break;
            }
            plant.apply(act("move_backward"));
        }
        plant.apply(act("write_obstacle"));
        assert_eq!(sensor(&mut plant, "map_updated"), 1);
        lessons.push(plant.measure("map_lessons_left").unwrap());
    }
    // Unknown, then five widenings of its clearance: six lessons, then none.
    assert_eq!(stale, [true, true, true, true, true, true, false, false]);
    assert_eq!(lessons, [6.0, 5.0, 4.0, 3.0, 2.0, 1.0, 0.0, 0.0, 0.0]);
    // A wall teaches the map nothing either.
    let walls_only = open_world(Vec::new(), 0.0);
    let mut plant = RoverPlant::new(&walls_only, &model).unwrap();
    for _ in 0..2000 {
        if sensor(&mut plant, "touch") != 0 {
            break;
        }
        plant.apply(act("move_forward"));
    }
    assert_ne!(sensor(&mut plant, "touch"), 0);
    assert_eq!(sensor(&mut plant, "map_updated"), 1);
    assert_eq!(sensor(&mut plant, "path_clear"), 0);
}

/// The race repair on the other side, on the spec `ranc learn specs/learn/rover-all.bnet --seed 4
/// --min-firm-rate 0.02` wrote before it existed: the network turned left toward the goal with the
/// object dead ahead and back right when the object's bearing left the band first, and no action
/// where it turns back is free of races. The repair changes the turn left instead (to a drive),
/// and the rover reaches the goal from the validation gate's first worlds; with the races kept it
/// goes round the two turns.
#[test]
fn a_race_with_no_way_out_on_its_own_side_is_repaired_on_the_other() {
    let text = std::fs::read_to_string("tests/specs/learned/rover-all-seed4.bnet").unwrap();
    let model = check_text("rover-all-seed4.bnet", &text, &CheckOptions::default())
        .model
        .unwrap();
    let compiled = |repair_races: bool| {
        let opts = ranc::compile::CompileOptions {
            repair_races,
            ..Default::default()
        };
        ranc::compile::compile(&model, &opts).ok().unwrap()
    };
    let repaired = compiled(true);
    let races = repaired.races.clone().expect("races found");
    assert!(
        races.changes >= 1 && races.left == 0 && races.not_taken.is_none(),
        "{races:?}"
    );
    // The goal to the left, the object dead ahead and away, no contact, a valid plan (digits index
    // each sensor's domain: a real's `-`, `0`, `+`; false, true).
    let mut digits = vec![0u32; model.sensors.len()];
    for (name, v) in [
        ("goal_heading", 0),
        ("goal_dist", 1),
        ("obj_heading", 1),
        ("obj_dist", 1),
        ("path_clear", 1),
        ("map_updated", 1),
    ] {
        digits[model.sensor_by_name(name).unwrap().idx()] = v;
    }
    let fires = |ran: &ranc::ran::Ran| {
        model
            .action(ran.behaviours[ran.firing(&digits).unwrap()].action)
            .name
            .clone()
    };
    let kept = compiled(false);
    assert_eq!(fires(&kept.ran), "turn_left");
    assert_ne!(fires(&repaired.ran), "turn_left");
    let reached = |ran: &ranc::ran::Ran| {
        (0..10)
            .filter(|k| {
                let w = World::generate(1_000_001 + k, &Default::default());
                let r = ranc::sim::simulate(&model, ran, &w, 20_000, false).unwrap();
                r.summary.outcome == ranc::exec::Outcome::Success
            })
            .count()
    };
    assert!(reached(&repaired.ran) >= 9);
    assert!(reached(&kept.ran) <= 5);
}
