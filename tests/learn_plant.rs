//! `ranc learn`'s code path on a robot that is not the rover: a lift with a
//! door, simulated here by its own continuous model. Exploration, learning,
//! the learned spec's text and its re-check all go through
//! `learn::session::learn_spec`, as `ranc learn` does for the rover.

use ranc::exec::{self, Explorable, Outcome, Plant};
use ranc::learn::session::{self, LearnOptions};
use ranc::model::{ActionId, Model};
use ranc::rng::Rng;
use ranc::spec::{check_text, CheckOptions};

const SPEC: &str = "spec lift
sensor floor: 0..3
sensor door_open: bool
goal floor = 3 & door_open
action up
action down
action open
action close
";

/// The car moves a tenth of a floor per tick, only with the door closed;
/// the door opens and closes at once, only when the car is level at a
/// floor.
struct Lift {
    height: f64,
    door_open: bool,
    actions: Vec<&'static str>,
}

impl Lift {
    fn new(model: &Model, height: f64, door_open: bool) -> Lift {
        Lift {
            height,
            door_open,
            actions: model
                .actions
                .iter()
                .map(|a| match a.name.as_str() {
                    "up" => "up",
                    "down" => "down",
                    "open" => "open",
                    _ => "close",
                })
                .collect(),
        }
    }

    fn level(&self) -> bool {
        (self.height - self.height.round()).abs() < 1e-9
    }
}

impl Plant for Lift {
    fn observe(&mut self) -> Vec<u32> {
        vec![self.height.floor().clamp(0.0, 3.0) as u32, u32::from(self.door_open)]
    }

    fn apply(&mut self, action: ActionId) {
        match self.actions[action.idx()] {
            "up" if !self.door_open => self.height = (self.height + 0.1).min(3.0),
            "down" if !self.door_open => self.height = (self.height - 0.1).max(0.0),
            "open" if self.level() => self.door_open = true,
            "close" => self.door_open = false,
            _ => {}
        }
        // Keep the height on the tenths grid, so that `level` is exact.
        self.height = (self.height * 10.0).round() / 10.0;
    }

    fn is_instant(&self, action: ActionId) -> bool {
        matches!(self.actions[action.idx()], "open" | "close")
    }
}

struct LiftEpisodes<'m>(&'m Model);

impl Explorable for LiftEpisodes<'_> {
    fn episode(&self, _seed: u64, rng: &mut Rng, explore: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
        let floor = rng.below(4) as f64;
        let door = rng.chance(1, 2);
        let mut lift = Lift::new(self.0, floor, door);
        explore(&mut lift, rng);
    }
}

fn model() -> Model {
    check_text("lift.bnet", SPEC, &CheckOptions::default()).model.unwrap()
}

#[test]
fn a_lift_is_learned_compiled_and_driven_to_its_goal() {
    let model = model();
    let opts = LearnOptions {
        samples: 4000,
        seed: 3,
        ..Default::default()
    };
    let s = session::learn_spec(&model, SPEC, &LiftEpisodes(&model), &opts, &|_| {}).unwrap();
    // The random exploration's 4000 transitions, then the rounds' on-policy ones.
    assert_eq!(s.rounds[0].samples, 4000);
    assert_eq!(s.rounds.len(), 1 + opts.rounds as usize);
    assert!(s.samples.len() > 4000);
    // The validation gate ran the kept network on held-out missions of the lift: all reach the goal,
    // and the header says so.
    let gate = s.gate().expect("a gate ran");
    assert_eq!((gate.missions, gate.successes), (200, 200), "{}", gate.line());
    assert!(s.text.contains("Validation gate passed: 200 of 200"), "{}", s.text);
    assert_eq!(s.learned.len(), 4, "every action declared without rules is learned");
    assert!(s.text.contains("action up {"), "{}", s.text);
    // The learned rules predict what the lift does: moving needs the door
    // closed, and `up` from floor 1 reaches floor 2.
    let up = s.model.action_by_name("up").unwrap();
    let state = |floor: u32, door: bool| s.model.encode(&[floor, u32::from(door)]);
    let space = s.model.space_set();
    assert_eq!(
        s.model.action_successors(up, state(1, false), |t| space.get(t)),
        vec![state(2, false)]
    );
    assert!(s
        .model
        .action_successors(up, state(1, true), |t| space.get(t))
        .is_empty());
    // The learned spec compiles into a verified network that drives the
    // real lift to the goal from every floor, with no unpredicted transition.
    let ran = ranc::compile::compile(&s.model, &Default::default())
        .expect("compiles")
        .ran;
    for floor in 0..4 {
        for door in [false, true] {
            let mut lift = Lift::new(&s.model, floor as f64, door);
            let r = exec::run(&s.model, &ran, &mut lift, 1000, false);
            assert_eq!(r.outcome, Outcome::Success, "from floor {floor}, door {door}");
            assert!(r.monitor.unpredicted.is_empty(), "{:?}", r.monitor.unpredicted);
        }
    }
}

#[test]
fn the_lift_learns_the_same_spec_on_any_thread_count() {
    let model = model();
    let opts = LearnOptions {
        samples: 1000,
        ..Default::default()
    };
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let a = one.install(|| session::learn_spec(&model, SPEC, &LiftEpisodes(&model), &opts, &|_| {}).unwrap());
    let b = session::learn_spec(&model, SPEC, &LiftEpisodes(&model), &opts, &|_| {}).unwrap();
    assert_eq!(a.text, b.text);
}

const TRACK: &str = "spec track
sensor pos: 0..3
goal pos = 3
action step
action back
action jump
";

/// A cart on a track of four positions. `step` and `back` move it one position. `jump` does
/// nothing, except from position 0 with the spring loaded: then it lands at 3. Only a drawn
/// exploration start loads the spring (an unusual start that no mission produces), and any action
/// unloads it.
struct Track {
    pos: u32,
    spring: bool,
    /// The spring stays loaded until a jump from 0 uses it (the variant for evidence from missions).
    sticky: bool,
    actions: Vec<String>,
}

impl Plant for Track {
    fn observe(&mut self) -> Vec<u32> {
        vec![self.pos]
    }

    fn apply(&mut self, action: ActionId) {
        match self.actions[action.idx()].as_str() {
            "step" => self.pos = (self.pos + 1).min(3),
            "back" => self.pos = self.pos.saturating_sub(1),
            _ if self.spring && self.pos == 0 => {
                self.pos = 3;
                self.spring = false;
            }
            _ => {}
        }
        self.spring &= self.sticky;
    }

    fn is_instant(&self, action: ActionId) -> bool {
        self.actions[action.idx()] == "jump"
    }
}

struct TrackEpisodes<'m>(&'m Model);

impl TrackEpisodes<'_> {
    fn track(&self, pos: u32, spring: bool) -> Track {
        Track {
            pos,
            spring,
            sticky: false,
            actions: self.0.actions.iter().map(|a| a.name.clone()).collect(),
        }
    }
}

/// The track whose spring stays loaded: half the exploration episodes load it, and then a jump
/// from 0 lands at 3 whenever the cart comes back to 0 (states reached by acting, so the landing is
/// firm by exploration's evidence); no mission loads it.
struct StickyTrackEpisodes<'m>(&'m Model);

impl Explorable for StickyTrackEpisodes<'_> {
    fn episode(&self, _seed: u64, rng: &mut Rng, explore: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
        let mut t = TrackEpisodes(self.0).track(rng.below(3) as u32, rng.chance(1, 2));
        t.sticky = true;
        explore(&mut t, rng);
    }

    fn mission(&self, _seed: u64, rng: &mut Rng, run: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
        let mut t = TrackEpisodes(self.0).track(0, false);
        t.sticky = true;
        run(&mut t, rng);
    }
}

impl Explorable for TrackEpisodes<'_> {
    fn episode(&self, _seed: u64, rng: &mut Rng, explore: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
        let pos = rng.below(3) as u32;
        let mut t = self.track(pos, rng.chance(1, 2));
        explore(&mut t, rng);
    }

    fn mission(&self, _seed: u64, rng: &mut Rng, run: &mut dyn FnMut(&mut dyn Plant, &mut Rng)) {
        let mut t = self.track(0, false);
        run(&mut t, rng);
    }
}

/// The outcome "jump lands at 3" occurs only from drawn starts. The learner writes its rule as
/// `possible`, and the compiled network does not rely on it: it steps from 0, and reaches the goal
/// in every held-out mission. Relying on the outcome (the same rules, all firm) would jump at 0, and
/// that network never reaches the goal from a mission's start. (A jump from 0 without the spring
/// does nothing, so by default the rule is `possible` for that reason first, `Tuning::stuck_not_firm`;
/// that is off here, to see the drawn starts' evidence alone.)
#[test]
fn an_outcome_seen_only_from_drawn_starts_is_not_relied_on() {
    let model = check_text("track.bnet", TRACK, &CheckOptions::default()).model.unwrap();
    let opts = |stuck_not_firm: bool| LearnOptions {
        samples: 4000,
        seed: 5,
        tuning: ranc::learn::Tuning {
            stuck_not_firm,
            ..Default::default()
        },
        ..Default::default()
    };
    let stuck = session::learn_spec(&model, TRACK, &TrackEpisodes(&model), &opts(true), &|_| {}).unwrap();
    assert!(
        stuck.text.contains("possible when pos = 0 then pos = 3")
            && stuck
                .text
                .contains("possible: the action changed nothing and moved no reading in"),
        "{}",
        stuck.text
    );
    let s = session::learn_spec(&model, TRACK, &TrackEpisodes(&model), &opts(false), &|_| {}).unwrap();
    let jump = s.model.action_by_name("jump").unwrap();
    let landing = s.model.action(jump).rules.iter().find(|r| {
        r.cond.eval(&[0]) && {
            let space = s.model.space_set();
            let mut out = Vec::new();
            s.model.rule_successors(r, 0, |t| space.get(t), &mut out);
            out.contains(&3)
        }
    });
    let landing = landing.expect("the landing was seen and learned");
    assert!(landing.possible, "{}", s.text);
    assert!(s.text.contains("possible when pos = 0 then pos = 3"), "{}", s.text);
    assert!(s.text.contains("seen only from drawn starts"), "{}", s.text);
    let gate = s.gate().expect("a gate ran");
    assert_eq!((gate.missions, gate.successes), (200, 200), "{}", gate.line());

    let action_at_0 = |m: &Model| {
        let ran = ranc::compile::compile(m, &Default::default()).expect("compiles").ran;
        let b = ran.firing(&[0]).expect("a behaviour fires at 0");
        (m.action(ran.behaviours[b].action).name.clone(), ran)
    };
    let (name, ran) = action_at_0(&s.model);
    assert_eq!(name, "step");
    let mut t = TrackEpisodes(&s.model).track(0, false);
    assert_eq!(exec::run(&s.model, &ran, &mut t, 100, false).outcome, Outcome::Success);

    // The same rules, every one firm: the compiler takes the jump, which a mission never lands.
    let mut trusting = s.model.clone();
    for a in &mut trusting.actions {
        for r in &mut a.rules {
            r.possible = false;
        }
    }
    let (name, ran) = action_at_0(&trusting);
    assert_eq!(name, "jump");
    let mut t = TrackEpisodes(&trusting).track(0, false);
    assert_ne!(exec::run(&trusting, &ran, &mut t, 100, false).outcome, Outcome::Success);
}

/// Evidence from missions: exploration lands the jump from 0 often (from states reached by acting),
/// so the exploration's network jumps, and no mission lands it. The round's missions meet the rule
/// in their own (mission, state) pairs, the learner writes it `possible` with the missions' counts,
/// and the round's network steps: the gate goes from 0 to all 200 missions. (Fairness refuted by
/// repetition would find the same; it is off here, to see the missions' evidence alone.) Without
/// the missions' evidence every round jumps. (The jumps that do nothing would make the rule
/// `possible` from the start, `Tuning::stuck_not_firm`: off here, as in the tests below.)
#[test]
fn an_outcome_missions_never_see_is_not_relied_on_after_a_round() {
    let model = check_text("track.bnet", TRACK, &CheckOptions::default()).model.unwrap();
    let opts = |mission_evidence: bool| track_options(tuning(mission_evidence), None);
    let s = session::learn_spec(&model, TRACK, &StickyTrackEpisodes(&model), &opts(true), &|_| {}).unwrap();
    let successes: Vec<u64> = s.rounds.iter().map(|r| r.gate.successes).collect();
    assert_eq!(successes, vec![0, 200], "{}", s.text);
    assert_eq!(s.kept_round, 1);
    assert!(s.text.contains("possible when pos = 0 then pos = 3"), "{}", s.text);
    assert!(s.text.contains("possible: missions met it in"), "{}", s.text);
    let off = session::learn_spec(&model, TRACK, &StickyTrackEpisodes(&model), &opts(false), &|_| {}).unwrap();
    let successes: Vec<u64> = off.rounds.iter().map(|r| r.gate.successes).collect();
    assert_eq!(successes, vec![0, 0], "{}", off.text);
    assert!(off.second_try.is_none());
}

/// The track's session: 4000 samples, seed 5, one round.
fn track_options(tuning: ranc::learn::Tuning, second_try: Option<ranc::learn::Tuning>) -> LearnOptions {
    LearnOptions {
        samples: 4000,
        seed: 5,
        rounds: 1,
        tuning,
        second_try,
        ..Default::default()
    }
}

fn tuning(mission_evidence: bool) -> ranc::learn::Tuning {
    ranc::learn::Tuning {
        max_unfair_share: 1.0,
        mission_evidence,
        stuck_not_firm: false,
        ..Default::default()
    }
}

/// The second try: where no round of a session passes the gate, the session runs again with
/// another tuning and the better kept round is written, the header saying so. Here the first
/// session judges rules without the missions' evidence (every gate 0 of 200, as above) and the
/// second with it (200 of 200): the second is kept. A second try that does no better leaves the
/// first.
#[test]
fn a_session_no_round_of_which_passes_the_gate_runs_again_and_the_better_is_kept() {
    let model = check_text("track.bnet", TRACK, &CheckOptions::default()).model.unwrap();
    let opts = |second: bool| track_options(tuning(false), Some(tuning(second)));
    let s = session::learn_spec(&model, TRACK, &StickyTrackEpisodes(&model), &opts(true), &|_| {}).unwrap();
    let st = s.second_try.as_ref().expect("a second try ran");
    assert!(st.taken);
    let successes: Vec<u64> = s.rounds.iter().map(|r| r.gate.successes).collect();
    assert_eq!(successes, vec![0, 200], "{}", s.text);
    let other: Vec<u64> = st.other_rounds.iter().map(|r| r.gate.successes).collect();
    assert_eq!(other, vec![0, 0]);
    assert!(
        s.text
            .contains("Second try: no round of a first session passed the gate (its best"),
        "{}",
        s.text
    );
    let same = session::learn_spec(&model, TRACK, &StickyTrackEpisodes(&model), &opts(false), &|_| {}).unwrap();
    assert!(!same.second_try.as_ref().expect("a second try ran").taken);
    assert!(!same.text.contains("Second try"), "{}", same.text);
}
