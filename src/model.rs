//! The typed model that every stage after the checker uses: sensors with
//! finite abstract domains, a mixed-radix encoding of abstract states, the
//! invariants, the goal, and each action's rules (events merged in).

use crate::bitset::Bitset;
use crate::diag::Span;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct SensorId(pub u32);

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct ActionId(pub u32);

impl SensorId {
    pub fn idx(self) -> usize {
        self.0 as usize
    }
}
impl ActionId {
    pub fn idx(self) -> usize {
        self.0 as usize
    }
}

/// The abstract domain of a sensor. Values are numbered `0..size()`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Domain {
    /// Values: false, true.
    Bool,
    /// Values: lo, lo+1, ..., hi.
    Int { lo: i64, hi: i64 },
    /// Values: negative, zero, positive.
    Real,
    /// Values: zero, positive.
    RealNonNeg,
}

impl Domain {
    pub fn size(&self) -> u64 {
        match self {
            Domain::Bool | Domain::RealNonNeg => 2,
            Domain::Real => 3,
            Domain::Int { lo, hi } => (*hi as i128 - *lo as i128 + 1).max(0) as u64,
        }
    }

    /// The value's text in a state table: `true`, `3`, `-`, `0`, `+`.
    pub fn label(&self, v: u32) -> String {
        match self {
            Domain::Bool => (if v == 1 { "true" } else { "false" }).to_string(),
            Domain::Int { lo, .. } => (lo + i64::from(v)).to_string(),
            Domain::Real => ["-", "0", "+"][v as usize].to_string(),
            Domain::RealNonNeg => ["0", "+"][v as usize].to_string(),
        }
    }

    /// Whether the value `v` has magnitude 0 (`false` for bool, which has no magnitude).
    pub fn is_zero(&self, v: u32) -> bool {
        match self {
            Domain::Bool => false,
            Domain::Real => v == 1,
            Domain::RealNonNeg => v == 0,
            Domain::Int { lo, .. } => *lo + i64::from(v) == 0,
        }
    }

    /// What the values `from` and `to` alone say about the magnitude: `Less` when it certainly
    /// decreased, `Equal` when it certainly stayed, `Greater` when it may have increased. A real's
    /// sign class hides its magnitude, so two nonzero readings may differ either way; integers are
    /// exact.
    pub fn magnitude_order(&self, from: u32, to: u32) -> std::cmp::Ordering {
        use std::cmp::Ordering;
        match self {
            Domain::Bool => Ordering::Equal,
            Domain::Int { lo, .. } => (lo + i64::from(to))
                .unsigned_abs()
                .cmp(&(lo + i64::from(from)).unsigned_abs()),
            Domain::Real | Domain::RealNonNeg => match (self.is_zero(from), self.is_zero(to)) {
                (true, true) => Ordering::Equal,
                (false, true) => Ordering::Less,
                _ => Ordering::Greater,
            },
        }
    }

    /// The values a transition may reach from `v` when the magnitude strictly decreases (`dec`) or
    /// increases (`inc`). A magnitude never crosses 0 (a continuous reading passes through the zero
    /// class first, and that is a different state), so a decrease keeps the sign or reaches 0, and
    /// an increase keeps the sign (or leaves 0 either way). Reals may stay in their class (the
    /// magnitude changes within it). Empty where the change is impossible: `dec` at 0, `inc` at
    /// the end of a range.
    pub fn magnitude_successors(&self, v: u32, dir: Direction) -> Vec<u32> {
        match (self, dir) {
            (Domain::Bool, _) => Vec::new(),
            (_, Direction::Keep) => vec![v],
            (Domain::Real, Direction::Dec) => match v {
                0 => vec![0, 1],
                2 => vec![1, 2],
                _ => Vec::new(),
            },
            (Domain::Real, Direction::Inc) => match v {
                1 => vec![0, 2],
                _ => vec![v],
            },
            (Domain::RealNonNeg, Direction::Dec) => {
                if v == 1 {
                    vec![0, 1]
                } else {
                    Vec::new()
                }
            }
            (Domain::RealNonNeg, Direction::Inc) => vec![1],
            (Domain::Int { lo, hi }, dir) => {
                let x = lo + i64::from(v);
                let (a, b) = match dir {
                    Direction::Dec if x > 0 => (0, x - 1),
                    Direction::Dec if x < 0 => (x + 1, 0),
                    Direction::Dec => return Vec::new(),
                    Direction::Inc if x > 0 => (x + 1, *hi),
                    Direction::Inc if x < 0 => (*lo, x - 1),
                    Direction::Inc => (*lo, *hi),
                    Direction::Keep => unreachable!("handled above"),
                };
                (a.max(*lo)..=b.min(*hi))
                    .filter(|&y| dir == Direction::Dec || y != 0)
                    .map(|y| (y - lo) as u32)
                    .collect()
            }
        }
    }

    /// The spec-language type.
    pub fn type_text(&self) -> String {
        match self {
            Domain::Bool => "bool".into(),
            Domain::Int { lo, hi } => format!("{lo}..{hi}"),
            Domain::Real => "real".into(),
            Domain::RealNonNeg => "real >= 0".into(),
        }
    }
}

/// A set of values of one sensor's domain.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct ValueSet {
    bits: Vec<u64>,
    /// The domain's size: up to 2^32 values (numbered by `u32`), so it is
    /// held as `u64`.
    size: u64,
}

impl ValueSet {
    pub fn empty(size: u64) -> ValueSet {
        ValueSet {
            bits: vec![0; size.div_ceil(64) as usize],
            size,
        }
    }
    pub fn full(size: u64) -> ValueSet {
        let mut s = ValueSet::empty(size);
        // A word at a time: a domain can have 2^32 values.
        for w in s.bits.iter_mut() {
            *w = u64::MAX;
        }
        if size % 64 != 0 {
            if let Some(last) = s.bits.last_mut() {
                *last = (1u64 << (size % 64)) - 1;
            }
        }
        s
    }
    pub fn single(size: u64, v: u32) -> ValueSet {
        let mut s = ValueSet::empty(size);
        s.insert(v);
        s
    }
    pub fn from_fn(size: u64, f: impl Fn(u32) -> bool) -> ValueSet {
        let mut s = ValueSet::empty(size);
        for v in (0..size).map(|v| v as u32) {
            if f(v) {
                s.insert(v);
            }
        }
        s
    }
    pub fn domain_size(&self) -> u64 {
        self.size
    }
    pub fn insert(&mut self, v: u32) {
        self.bits[(v / 64) as usize] |= 1 << (v % 64);
    }
    pub fn contains(&self, v: u32) -> bool {
        u64::from(v) < self.size && (self.bits[(v / 64) as usize] >> (v % 64)) & 1 == 1
    }
    pub fn len(&self) -> u64 {
        self.bits.iter().map(|w| u64::from(w.count_ones())).sum()
    }
    pub fn is_empty(&self) -> bool {
        self.bits.iter().all(|&w| w == 0)
    }
    pub fn is_full(&self) -> bool {
        self.len() == self.size
    }
    pub fn iter(&self) -> impl Iterator<Item = u32> + '_ {
        (0..self.size).map(|v| v as u32).filter(|&v| self.contains(v))
    }
    pub fn complement(&self) -> ValueSet {
        ValueSet::from_fn(self.size, |v| !self.contains(v))
    }
    pub fn intersect(&self, o: &ValueSet) -> ValueSet {
        ValueSet::from_fn(self.size, |v| self.contains(v) && o.contains(v))
    }
}

/// A formula over the abstract sensor values.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Formula {
    Const(bool),
    /// The sensor's value is in the set.
    In(SensorId, ValueSet),
    Not(Box<Formula>),
    And(Vec<Formula>),
    Or(Vec<Formula>),
    Implies(Box<Formula>, Box<Formula>),
}

impl Formula {
    /// Evaluates in one state, given as its digits (one value per sensor).
    pub fn eval(&self, digits: &[u32]) -> bool {
        match self {
            Formula::Const(b) => *b,
            Formula::In(s, vs) => vs.contains(digits[s.idx()]),
            Formula::Not(f) => !f.eval(digits),
            Formula::And(fs) => fs.iter().all(|f| f.eval(digits)),
            Formula::Or(fs) => fs.iter().any(|f| f.eval(digits)),
            Formula::Implies(a, b) => !a.eval(digits) || b.eval(digits),
        }
    }

    /// The sensors the formula mentions.
    pub fn sensors(&self, out: &mut Vec<SensorId>) {
        match self {
            Formula::Const(_) => {}
            Formula::In(s, _) => out.push(*s),
            Formula::Not(f) => f.sensors(out),
            Formula::And(fs) | Formula::Or(fs) => fs.iter().for_each(|f| f.sensors(out)),
            Formula::Implies(a, b) => {
                a.sensors(out);
                b.sensors(out);
            }
        }
    }

    /// A conjunction, flattening nested ones and dropping `true`.
    pub fn and(parts: Vec<Formula>) -> Formula {
        let mut xs = Vec::new();
        for p in parts {
            match p {
                Formula::Const(true) => {}
                Formula::And(inner) => xs.extend(inner),
                other => xs.push(other),
            }
        }
        match xs.len() {
            0 => Formula::Const(true),
            1 => xs.pop().unwrap(),
            _ => Formula::And(xs),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sensor {
    pub name: String,
    pub domain: Domain,
    pub is_virtual: bool,
    pub span: Span,
}

/// One effect: the values the sensor may take next.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Effect {
    pub sensor: SensorId,
    pub values: ValueSet,
}

/// Where a rule was written: in the action itself or in an event during it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "name", rename_all = "snake_case")]
pub enum Origin {
    Action,
    Event(String),
}

/// What a magnitude effect is about: a numeric sensor (its distance from 0) or a measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(tag = "kind", content = "index", rename_all = "snake_case")]
pub enum Quantity {
    Sensor(SensorId),
    Measure(u32),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Dec,
    Inc,
    /// Neither: the magnitude stays as it is.
    Keep,
}

impl Direction {
    /// The effect's word in the spec language.
    pub fn word(self) -> &'static str {
        match self {
            Direction::Dec => "dec",
            Direction::Inc => "inc",
            Direction::Keep => "keep",
        }
    }
}

/// `dec q`, `inc q` or `keep q`: the quantity's magnitude strictly decreases (increases) over the transition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Magnitude {
    pub quantity: Quantity,
    pub dir: Direction,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rule {
    /// `possible when ...`: an outcome that may happen (the monitor expects it, and every network
    /// must be safe under it) but that no network may rely on to make progress: the data showed it
    /// too rarely, or only from starts no mission produces (docs/semantics.md, "Possible outcomes").
    #[serde(default)]
    pub possible: bool,
    /// `rate K of N`: the outcome was seen K times in N tries where the rule applies. It weights
    /// the compiler's expected steps (docs/semantics.md, "Rates and ticks") and changes no verdict.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<(u64, u64)>,
    /// `ticks T`: the outcome takes T ticks on average. Where rules have ticks, the compiler's
    /// expected objective counts ticks instead of steps (docs/semantics.md, "Rates and ticks").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ticks: Option<u64>,
    pub cond: Formula,
    pub effects: Vec<Effect>,
    /// The rule's magnitude effects, in the order written.
    #[serde(default)]
    pub magnitudes: Vec<Magnitude>,
    pub origin: Origin,
    pub span: Span,
}

impl Rule {
    /// The values the rule can give `sensor` (as a set over its domain), or `None` when the rule
    /// does not change it: a value effect's values, narrowed by a magnitude effect on the same
    /// sensor; with only `dec`/`inc`, every value the change can reach from some value (`keep`
    /// gives nothing).
    pub fn values_given(&self, model: &Model, sensor: SensorId) -> Option<ValueSet> {
        let domain = &model.sensors[sensor.idx()].domain;
        let size = domain.size();
        let effect = self.effects.iter().find(|e| e.sensor == sensor);
        let magnitude = self
            .magnitudes
            .iter()
            .find(|m| m.quantity == Quantity::Sensor(sensor) && m.dir != Direction::Keep);
        match (effect, magnitude) {
            (Some(e), None) => Some(e.values.clone()),
            (e, Some(m)) => {
                let mut reach = ValueSet::empty(size);
                for u in 0..size as u32 {
                    for w in domain.magnitude_successors(u, m.dir) {
                        if e.is_none_or(|e| e.values.contains(w)) {
                            reach.insert(w);
                        }
                    }
                }
                Some(reach)
            }
            (None, None) => None,
        }
    }

    /// Whether the rule can give `sensor` the value `value`.
    pub fn gives(&self, model: &Model, sensor: SensorId, value: u32) -> bool {
        self.values_given(model, sensor).is_some_and(|vs| vs.contains(value))
    }

    /// The sensors the rule can change: its value effects' and its `dec`/`inc` effects'.
    pub fn changed_sensors(&self) -> Vec<SensorId> {
        let mut out: Vec<SensorId> = self.effects.iter().map(|e| e.sensor).collect();
        for m in &self.magnitudes {
            if let (Quantity::Sensor(s), false) = (m.quantity, m.dir == Direction::Keep) {
                if !out.contains(&s) {
                    out.push(s);
                }
            }
        }
        out
    }
}

/// Which quantities a transition decreases and which it may increase, as bit masks over
/// [`QuantityIndex`] positions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct EdgeLabel {
    pub dec: u64,
    pub inc: u64,
}

/// A rule's explicit magnitude labels: what it decreases, increases, and every quantity it names.
#[derive(Clone, Copy, Debug, Default)]
pub struct RuleLabel {
    pub dec: u64,
    pub inc: u64,
    pub explicit: u64,
}

/// The quantities a termination argument can use: the numeric sensors in declaration order, then the
/// measures. At most [`QuantityIndex::MAX`], so that a label is two words.
#[derive(Clone, Debug)]
pub struct QuantityIndex {
    pub quantities: Vec<Quantity>,
    /// For each sensor, its position among the quantities (bool sensors have none).
    sensor_pos: Vec<Option<u8>>,
}

impl QuantityIndex {
    pub const MAX: usize = 64;

    /// The index, or `None` when the spec has more than [`QuantityIndex::MAX`] quantities.
    pub fn new(model: &Model) -> Option<QuantityIndex> {
        let mut quantities = Vec::new();
        let mut sensor_pos = Vec::with_capacity(model.sensors.len());
        for (i, s) in model.sensors.iter().enumerate() {
            if s.domain == Domain::Bool {
                sensor_pos.push(None);
            } else {
                sensor_pos.push(Some(quantities.len().min(255) as u8));
                quantities.push(Quantity::Sensor(SensorId(i as u32)));
            }
        }
        quantities.extend((0..model.measures.len() as u32).map(Quantity::Measure));
        (quantities.len() <= Self::MAX).then_some(QuantityIndex { quantities, sensor_pos })
    }

    pub fn pos(&self, q: Quantity) -> usize {
        match q {
            Quantity::Sensor(s) => self.sensor_pos[s.idx()].map(usize::from).unwrap_or(usize::MAX),
            Quantity::Measure(m) => self.sensor_pos.iter().flatten().count() + m as usize,
        }
    }

    /// The label of a transition of `rule` from the valuation `from` to `to` (digits). Explicit
    /// `dec`/`inc` effects say what they say; a numeric sensor without one decreases when it
    /// reaches 0, and otherwise may increase unless it stays at 0 (integers are compared exactly);
    /// a measure changes only by its explicit effects.
    pub fn label(&self, model: &Model, rule: &Rule, from: &[u32], to: &[u32]) -> EdgeLabel {
        let mut l = EdgeLabel::default();
        let bit = |p: usize| 1u64.checked_shl(p as u32).unwrap_or(0);
        let mut explicit = 0u64;
        for m in &rule.magnitudes {
            let b = bit(self.pos(m.quantity));
            explicit |= b;
            match m.dir {
                Direction::Dec => l.dec |= b,
                Direction::Inc => l.inc |= b,
                Direction::Keep => {}
            }
        }
        for (i, s) in model.sensors.iter().enumerate() {
            let Some(p) = self.sensor_pos[i] else { continue };
            let b = bit(usize::from(p));
            if explicit & b != 0 {
                continue;
            }
            match s.domain.magnitude_order(from[i], to[i]) {
                std::cmp::Ordering::Less => l.dec |= b,
                std::cmp::Ordering::Greater => l.inc |= b,
                std::cmp::Ordering::Equal => {}
            }
        }
        l
    }

    /// The part of a rule's labels that its magnitude effects fix, computed once per rule for
    /// [`QuantityIndex::label_states`].
    pub fn rule_label(&self, rule: &Rule) -> RuleLabel {
        let bit = |p: usize| 1u64.checked_shl(p as u32).unwrap_or(0);
        let mut l = RuleLabel::default();
        for m in &rule.magnitudes {
            let b = bit(self.pos(m.quantity));
            l.explicit |= b;
            match m.dir {
                Direction::Dec => l.dec |= b,
                Direction::Inc => l.inc |= b,
                Direction::Keep => {}
            }
        }
        l
    }

    /// [`QuantityIndex::label`] from the two states' indices: only the numeric sensors' digits are
    /// read (the verifier labels millions of edges; the certificate checker uses `label`).
    pub fn label_states(&self, model: &Model, rule: &RuleLabel, from: u64, to: u64) -> EdgeLabel {
        let mut l = EdgeLabel {
            dec: rule.dec,
            inc: rule.inc,
        };
        for (i, p) in self.sensor_pos.iter().enumerate() {
            let Some(p) = p else { continue };
            let b = 1u64 << p;
            if rule.explicit & b != 0 {
                continue;
            }
            let (stride, size) = (model.strides[i], model.sensors[i].domain.size());
            let (a, z) = ((from / stride % size) as u32, (to / stride % size) as u32);
            match model.sensors[i].domain.magnitude_order(a, z) {
                std::cmp::Ordering::Less => l.dec |= b,
                std::cmp::Ordering::Greater => l.inc |= b,
                std::cmp::Ordering::Equal => {}
            }
        }
        l
    }

    /// The names of the quantities in a mask.
    pub fn names(&self, model: &Model, mask: u64) -> Vec<String> {
        (0..self.quantities.len())
            .filter(|&p| mask >> p & 1 == 1)
            .map(|p| model.quantity_name(self.quantities[p]).to_string())
            .collect()
    }
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Action {
    pub name: String,
    pub rules: Vec<Rule>,
    /// Declared without rules (`action NAME`): to be learned.
    pub to_learn: bool,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Model {
    pub name: String,
    /// The file the model was checked from, for diagnostics.
    pub source: String,
    pub sensors: Vec<Sensor>,
    pub invariants: Vec<Formula>,
    pub goal: Formula,
    pub actions: Vec<Action>,
    /// Strides of the mixed-radix state encoding: state index =
    /// sum of value(sensor i) * strides[i]; sensor 0 varies fastest.
    pub strides: Vec<u64>,
    /// The number of valuations (the product of the domain sizes); the
    /// states are those of them that satisfy every invariant.
    pub n_valuations: u64,
    /// The measures (`measure NAME`), in declaration order: quantities that order cycles, not part
    /// of the state.
    #[serde(default)]
    pub measures: Vec<String>,
}

impl Model {
    pub fn sensor_by_name(&self, name: &str) -> Option<SensorId> {
        self.sensors
            .iter()
            .position(|s| s.name == name)
            .map(|i| SensorId(i as u32))
    }

    pub fn action_by_name(&self, name: &str) -> Option<ActionId> {
        self.actions
            .iter()
            .position(|a| a.name == name)
            .map(|i| ActionId(i as u32))
    }

    pub fn action(&self, a: ActionId) -> &Action {
        &self.actions[a.idx()]
    }

    pub fn sensor(&self, s: SensorId) -> &Sensor {
        &self.sensors[s.idx()]
    }

    /// The value of one sensor in a state.
    #[inline]
    pub fn digit(&self, state: u64, s: SensorId) -> u32 {
        ((state / self.strides[s.idx()]) % self.sensors[s.idx()].domain.size()) as u32
    }

    pub fn decode(&self, state: u64, digits: &mut Vec<u32>) {
        digits.clear();
        let mut rest = state;
        for s in &self.sensors {
            let d = s.domain.size();
            digits.push((rest % d) as u32);
            rest /= d;
        }
    }

    pub fn encode(&self, digits: &[u32]) -> u64 {
        digits
            .iter()
            .zip(&self.strides)
            .map(|(&v, &st)| u64::from(v) * st)
            .sum()
    }

    /// Whether a state satisfies every invariant, evaluated directly.
    pub fn in_space(&self, digits: &[u32]) -> bool {
        self.invariants.iter().all(|f| f.eval(digits))
    }

    /// The successor function: the states that `rule` can lead to from
    /// `state` (whose condition is taken to hold), excluding `state` itself
    /// and states outside the space. Every stage that needs transitions
    /// goes through [`RuleKernel::successors`]; this is its convenient form.
    pub fn rule_successors(&self, rule: &Rule, state: u64, in_space: impl Fn(u64) -> bool, out: &mut Vec<u64>) {
        let k = RuleKernel::new(self, rule);
        let mut scratch = Vec::new();
        k.successors(state, in_space, &mut scratch, &mut |t| out.push(t));
    }

    /// All successors of an action in a state, deduplicated and sorted,
    /// with rule conditions evaluated directly on the state's digits.
    pub fn action_successors(&self, a: ActionId, state: u64, in_space: impl Fn(u64) -> bool + Copy) -> Vec<u64> {
        self.successors_of(a, state, in_space, true)
    }

    /// The successors of an action a network may rely on: those of its rules that are not
    /// `possible`.
    pub fn action_firm_successors(&self, a: ActionId, state: u64, in_space: impl Fn(u64) -> bool + Copy) -> Vec<u64> {
        self.successors_of(a, state, in_space, false)
    }

    fn successors_of(
        &self,
        a: ActionId,
        state: u64,
        in_space: impl Fn(u64) -> bool + Copy,
        possible: bool,
    ) -> Vec<u64> {
        let mut digits = Vec::new();
        self.decode(state, &mut digits);
        let mut out = Vec::new();
        let mut scratch = Vec::new();
        for r in &self.action(a).rules {
            if (possible || !r.possible) && r.cond.eval(&digits) {
                RuleKernel::new(self, r).successors(state, in_space, &mut scratch, &mut |t| out.push(t));
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// The set of valuations where `sensor`'s value is in `values`, built a
    /// word or a run at a time rather than a bit at a time.
    pub fn atom_set(&self, sensor: SensorId, values: &ValueSet) -> Bitset {
        let n = self.n_valuations;
        let stride = self.strides[sensor.idx()];
        let d = self.sensors[sensor.idx()].domain.size();
        let period = stride * d;
        let mut b = Bitset::new(n);
        if values.is_empty() {
            return b;
        }
        if values.is_full() {
            return Bitset::full(n);
        }
        if stride >= 64 {
            let mut block = 0;
            while block < n {
                for v in values.iter() {
                    let s = block + u64::from(v) * stride;
                    b.set_range(s, s + stride);
                }
                block += period;
            }
            return b;
        }
        // A low sensor: the pattern repeats every lcm(period, 64) bits,
        // which is a whole number of words; build one repetition and copy it.
        let lcm = period / gcd(period, 64) * 64;
        let prefix = lcm.min(n);
        let (mut digit, mut within) = (0u64, 0u64);
        for i in 0..prefix {
            if values.contains(digit as u32) {
                b.set(i);
            }
            within += 1;
            if within == stride {
                within = 0;
                digit += 1;
                if digit == d {
                    digit = 0;
                }
            }
        }
        if prefix < n {
            let rep = (lcm / 64) as usize;
            let words = b.words_mut();
            for i in rep..words.len() {
                words[i] = words[i - rep];
            }
            // The copy may have set bits past the end in the last word.
            let mut trimmed = Bitset::full(n);
            trimmed.and_with(&b);
            b = trimmed;
        }
        b
    }

    /// The set of valuations that satisfy a formula (invariants not applied).
    pub fn eval_set(&self, f: &Formula) -> Bitset {
        match f {
            Formula::Const(true) => Bitset::full(self.n_valuations),
            Formula::Const(false) => Bitset::new(self.n_valuations),
            Formula::In(s, vs) => self.atom_set(*s, vs),
            Formula::Not(g) => {
                let mut b = self.eval_set(g);
                b.negate();
                b
            }
            Formula::And(fs) => {
                let mut b = Bitset::full(self.n_valuations);
                for g in fs {
                    b.and_with(&self.eval_set(g));
                }
                b
            }
            Formula::Or(fs) => {
                let mut b = Bitset::new(self.n_valuations);
                for g in fs {
                    b.or_with(&self.eval_set(g));
                }
                b
            }
            Formula::Implies(a, c) => {
                let mut b = self.eval_set(a);
                b.negate();
                b.or_with(&self.eval_set(c));
                b
            }
        }
    }

    /// The state space S: the valuations that satisfy every invariant.
    pub fn space_set(&self) -> Bitset {
        let mut b = Bitset::full(self.n_valuations);
        for inv in &self.invariants {
            b.and_with(&self.eval_set(inv));
        }
        b
    }

    /// A state as `name=value` pairs, for tables and messages.
    pub fn state_text(&self, state: u64) -> String {
        let mut digits = Vec::new();
        self.decode(state, &mut digits);
        self.sensors
            .iter()
            .zip(&digits)
            .map(|(s, &v)| format!("{}={}", s.name, s.domain.label(v)))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The state as a conjunction in the spec language.
    pub fn state_formula(&self, state: u64) -> Formula {
        let mut digits = Vec::new();
        self.decode(state, &mut digits);
        Formula::And(
            digits
                .iter()
                .enumerate()
                .map(|(i, &v)| Formula::In(SensorId(i as u32), ValueSet::single(self.sensors[i].domain.size(), v)))
                .collect(),
        )
    }

    /// A hash of the model's meaning (not its spans or comments), written
    /// into RAN files so that verify can refuse a network for another spec.
    pub fn spec_hash(&self) -> String {
        let mut text = format!("spec {}\n", self.name);
        for s in &self.sensors {
            text.push_str(&format!("sensor {}: {}\n", s.name, s.domain.type_text()));
        }
        for inv in &self.invariants {
            text.push_str(&format!("invariant {}\n", self.formula_text(inv)));
        }
        text.push_str(&format!("goal {}\n", self.formula_text(&self.goal)));
        for m in &self.measures {
            text.push_str(&format!("measure {m}\n"));
        }
        for a in &self.actions {
            text.push_str(&format!("action {}\n", a.name));
            for r in &a.rules {
                // Rates only weigh the compiler's choice: a network stays valid when they change.
                text.push_str(&self.rule_text(&Rule {
                    rate: None,
                    ticks: None,
                    ..r.clone()
                }));
                text.push('\n');
            }
        }
        format!("fnv1a64:{:016x}", fnv1a(text.as_bytes()))
    }

    /// A rule in spec-language syntax: `[possible ]when COND then EFFECTS[ rate K of N][ ticks T]`.
    pub fn rule_text(&self, r: &Rule) -> String {
        format!(
            "{}when {} then {}{}{}",
            if r.possible { "possible " } else { "" },
            self.formula_text(&r.cond),
            self.rule_effects_text(r),
            r.rate.map(|(k, n)| format!(" rate {k} of {n}")).unwrap_or_default(),
            r.ticks.map(|t| format!(" ticks {t}")).unwrap_or_default()
        )
    }

    /// A formula in spec-language syntax, with as few parentheses as the
    /// precedence allows.
    pub fn formula_text(&self, f: &Formula) -> String {
        let mut out = String::new();
        self.write_formula(f, 0, &mut out);
        out
    }

    fn write_formula(&self, f: &Formula, ctx: u8, out: &mut String) {
        // Precedence: 0 implies, 1 or, 2 and, 3 unary.
        let (prec, text): (u8, Option<String>) = match f {
            Formula::Const(b) => (3, Some(b.to_string())),
            Formula::In(s, vs) => {
                let t = self.atom_text(*s, vs);
                let p = if t.contains(" | ") { 1 } else { 3 };
                (p, Some(t))
            }
            Formula::Not(_) => (3, None),
            Formula::And(_) => (2, None),
            Formula::Or(_) => (1, None),
            Formula::Implies(..) => (0, None),
        };
        let paren = prec < ctx;
        if paren {
            out.push('(');
        }
        match (f, text) {
            (_, Some(t)) => out.push_str(&t),
            (Formula::Not(g), None) => {
                out.push('!');
                self.write_formula(g, 3, out);
            }
            (Formula::And(fs), None) | (Formula::Or(fs), None) => {
                let (sep, inner) = if matches!(f, Formula::And(_)) {
                    (" & ", 3)
                } else {
                    (" | ", 2)
                };
                for (i, g) in fs.iter().enumerate() {
                    if i > 0 {
                        out.push_str(sep);
                    }
                    self.write_formula(g, inner, out);
                }
            }
            (Formula::Implies(a, b), None) => {
                self.write_formula(a, 1, out);
                out.push_str(" => ");
                self.write_formula(b, 0, out);
            }
            _ => unreachable!("every formula kind is handled above"),
        }
        if paren {
            out.push(')');
        }
    }

    /// `x in set` written the most readable way the language allows.
    pub fn atom_text(&self, s: SensorId, vs: &ValueSet) -> String {
        let sensor = &self.sensors[s.idx()];
        let name = &sensor.name;
        if vs.is_empty() {
            return "false".into();
        }
        if vs.is_full() {
            return "true".into();
        }
        let has = |v: u32| vs.contains(v);
        match &sensor.domain {
            Domain::Bool => {
                if has(1) {
                    name.clone()
                } else {
                    format!("!{name}")
                }
            }
            Domain::Real => match (has(0), has(1), has(2)) {
                (true, false, false) => format!("{name} < 0"),
                (false, true, false) => format!("{name} = 0"),
                (false, false, true) => format!("{name} > 0"),
                (true, true, false) => format!("{name} <= 0"),
                (false, true, true) => format!("{name} >= 0"),
                _ => format!("{name} != 0"),
            },
            Domain::RealNonNeg => {
                if has(0) {
                    format!("{name} = 0")
                } else {
                    format!("{name} > 0")
                }
            }
            Domain::Int { lo, hi } => {
                let vals: Vec<i64> = vs.iter().map(|v| lo + i64::from(v)).collect();
                let n = vals.len();
                let contiguous = vals.windows(2).all(|w| w[1] == w[0] + 1);
                if n == 1 {
                    format!("{name} = {}", vals[0])
                } else if vs.complement().len() == 1 {
                    let missing = lo + i64::from(vs.complement().iter().next().unwrap_or(0));
                    format!("{name} != {missing}")
                } else if contiguous && vals[0] == *lo {
                    format!("{name} <= {}", vals[n - 1])
                } else if contiguous && vals[n - 1] == *hi {
                    format!("{name} >= {}", vals[0])
                } else if contiguous {
                    format!("{name} in {}..{}", vals[0], vals[n - 1])
                } else {
                    let items: Vec<String> = vals.iter().map(|v| v.to_string()).collect();
                    format!("{name} in {{{}}}", items.join(", "))
                }
            }
        }
    }

    /// Effects written as in a rule's `then` part.
    pub fn quantity_name(&self, q: Quantity) -> &str {
        match q {
            Quantity::Sensor(s) => &self.sensors[s.idx()].name,
            Quantity::Measure(m) => &self.measures[m as usize],
        }
    }

    /// A rule's effects with its magnitude effects after them (`obj_dist = 0, dec obj_dist`).
    pub fn rule_effects_text(&self, rule: &Rule) -> String {
        let mut parts = vec![self.effects_text(&rule.effects)];
        parts.retain(|p| !p.is_empty());
        for m in &rule.magnitudes {
            let word = m.dir.word();
            parts.push(format!("{word} {}", self.quantity_name(m.quantity)));
        }
        parts.join(", ")
    }

    pub fn effects_text(&self, effects: &[Effect]) -> String {
        effects
            .iter()
            .map(|e| {
                if e.values.is_full() {
                    format!("{} = *", self.sensors[e.sensor.idx()].name)
                } else {
                    self.atom_text(e.sensor, &e.values)
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A rule's effects prepared for enumerating successors without allocating:
/// for each effect, the sensor's stride, domain size and allowed values.
#[derive(Clone, Debug)]
pub struct RuleKernel {
    effects: Vec<(u64, u64, Vec<u64>)>,
    /// For each effect, (shift, mask) when stride and size are powers of
    /// two, so that reading the digit needs no division.
    pow2: Vec<Option<(u32, u64)>>,
    /// For rules with magnitude effects on sensors: per effect, the allowed values by the sensor's
    /// current value (`None`: the effect's own list). Empty for every other rule.
    by_source: Vec<Option<Vec<Vec<u64>>>>,
}

impl RuleKernel {
    pub fn new(model: &Model, rule: &Rule) -> RuleKernel {
        let mut effects: Vec<(u64, u64, Vec<u64>)> = rule
            .effects
            .iter()
            .map(|e| {
                let i = e.sensor.idx();
                (
                    model.strides[i],
                    model.sensors[i].domain.size(),
                    e.values.iter().map(u64::from).collect(),
                )
            })
            .collect();
        // A magnitude effect on a sensor makes the allowed values depend on the current one: the
        // per-source lists are the magnitude's successors within the effect's values (all values
        // when the rule names the sensor only in `dec`/`inc`).
        let mut by_source: Vec<Option<Vec<Vec<u64>>>> = vec![None; effects.len()];
        for m in &rule.magnitudes {
            let Quantity::Sensor(sid) = m.quantity else { continue };
            let i = sid.idx();
            let domain = &model.sensors[i].domain;
            let k = match rule.effects.iter().position(|e| e.sensor == sid) {
                Some(k) => k,
                None => {
                    effects.push((model.strides[i], domain.size(), (0..domain.size()).collect()));
                    by_source.push(None);
                    effects.len() - 1
                }
            };
            let base = &effects[k].2;
            let lists = (0..domain.size() as u32)
                .map(|v| {
                    domain
                        .magnitude_successors(v, m.dir)
                        .into_iter()
                        .map(u64::from)
                        .filter(|x| base.contains(x))
                        .collect()
                })
                .collect();
            by_source[k] = Some(lists);
        }
        let pow2 = effects
            .iter()
            .map(|&(stride, size, _)| {
                (stride.is_power_of_two() && size.is_power_of_two()).then(|| (stride.trailing_zeros(), size - 1))
            })
            .collect();
        let magnitude = by_source.iter().any(Option::is_some);
        RuleKernel {
            effects,
            pow2,
            by_source: if magnitude { by_source } else { Vec::new() },
        }
    }

    #[inline]
    fn digit(&self, k: usize, state: u64) -> u64 {
        match self.pow2[k] {
            Some((shift, mask)) => (state >> shift) & mask,
            None => state / self.effects[k].0 % self.effects[k].1,
        }
    }

    /// Calls `emit` with every state that differs from `state` only in the
    /// effects' sensors, takes allowed values there, differs from `state`,
    /// and is in the space. `scratch` is reused between calls.
    #[inline]
    pub fn successors(
        &self,
        state: u64,
        in_space: impl Fn(u64) -> bool,
        scratch: &mut Vec<usize>,
        emit: &mut impl FnMut(u64),
    ) {
        if !self.by_source.is_empty() {
            return self.successors_by_source(state, in_space, scratch, emit);
        }
        let effects = &self.effects;
        if effects.iter().any(|(_, _, vals)| vals.is_empty()) {
            return;
        }
        // The state with every effect sensor set to value 0.
        let mut base = state;
        for (k, &(stride, _, _)) in effects.iter().enumerate() {
            base -= self.digit(k, state) * stride;
        }
        if let [(stride, _, vals)] = effects.as_slice() {
            for &v in vals {
                let next = base + v * stride;
                if next != state && in_space(next) {
                    emit(next);
                }
            }
            return;
        }
        // No list to allocate on this, the verifier's hot path.
        self.odometer(state, base, |k| self.effects[k].2.as_slice(), in_space, scratch, emit);
    }

    /// Emits `base` plus every combination of one value per effect from `lists` (each times its
    /// sensor's stride) that differs from `state` and is in the space.
    fn odometer<'s>(
        &'s self,
        state: u64,
        base: u64,
        list: impl Fn(usize) -> &'s [u64],
        in_space: impl Fn(u64) -> bool,
        scratch: &mut Vec<usize>,
        emit: &mut impl FnMut(u64),
    ) {
        scratch.clear();
        scratch.resize(self.effects.len(), 0);
        loop {
            let next = base
                + self
                    .effects
                    .iter()
                    .zip(scratch.iter())
                    .enumerate()
                    .map(|(k, ((stride, _, _), &p))| list(k)[p] * stride)
                    .sum::<u64>();
            if next != state && in_space(next) {
                emit(next);
            }
            let mut k = 0;
            loop {
                if k == scratch.len() {
                    return;
                }
                scratch[k] += 1;
                if scratch[k] < list(k).len() {
                    break;
                }
                scratch[k] = 0;
                k += 1;
            }
        }
    }
}

impl RuleKernel {
    /// [`RuleKernel::successors`] for a rule with magnitude effects: the same odometer, over value
    /// lists chosen by the state's current digits.
    fn successors_by_source(
        &self,
        state: u64,
        in_space: impl Fn(u64) -> bool,
        scratch: &mut Vec<usize>,
        emit: &mut impl FnMut(u64),
    ) {
        let lists: Vec<&[u64]> = (0..self.effects.len())
            .map(|k| match &self.by_source[k] {
                Some(by) => by[self.digit(k, state) as usize].as_slice(),
                None => self.effects[k].2.as_slice(),
            })
            .collect();
        if lists.iter().any(|l| l.is_empty()) {
            return;
        }
        let mut base = state;
        for (k, &(stride, _, _)) in self.effects.iter().enumerate() {
            base -= self.digit(k, state) * stride;
        }
        self.odometer(state, base, |k| lists[k], in_space, scratch, emit);
    }
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::ValueSet;

    /// The largest domain a sensor can have, 2^32 values: its size is not
    /// truncated (it once read as 0, and every test of it as unsatisfiable).
    #[test]
    fn a_value_set_of_a_two_to_the_32_domain_keeps_its_size() {
        let size = 1u64 << 32;
        let s = ValueSet::single(size, 0);
        assert_eq!(s.domain_size(), size);
        assert!(s.contains(0) && !s.contains(1) && !s.contains(u32::MAX));
        assert_eq!(s.len(), 1);
        let top = ValueSet::single(size, u32::MAX);
        assert!(top.contains(u32::MAX));
        let full = ValueSet::full(70);
        assert!(full.is_full() && full.contains(69) && !full.contains(70));
        assert_eq!(full.len(), 70);
    }
}
