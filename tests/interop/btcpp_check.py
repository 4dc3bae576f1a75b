"""Checks ranc's BehaviorTree.CPP v4 export against the real library (the `behaviortreepy` wheel,
which has BehaviorTree.CPP inside).

For each (spec, network) pair it exports the tree (`ranc export --format btcpp`) and the state
table (`ranc export --format states`: ranc's executor's choice in every state), loads the XML into
BehaviorTree.CPP's factory with one stateful action node registered per spec action, and checks:

1. every state: with the tree halted and the blackboard set to the state, one tick starts the
   action ranc fires there (SUCCESS in a goal state, FAILURE where nothing fires);
2. closed loop: from seeded random start states, a toy plant that follows the spec (it moves to one
   of the firing action's successors, drawn at random) is ticked without halting, so that
   pre-emption and continuing actions are BehaviorTree.CPP's own; each tick's running action must
   be the one ranc fires in that state.

Usage: btcpp_check.py RANC SPEC RAN [SPEC RAN ...] [--random N] ; prints a summary, exits 1 on a
mismatch (printing the state), 77 when behaviortreepy cannot be imported.
"""

import json
import os
import random
import subprocess
import sys
import tempfile

try:
    import behaviortreepy as bt
except ImportError as e:  # the caller decides whether that is a skip or a failure
    print(f"behaviortreepy cannot be imported: {e}", file=sys.stderr)
    sys.exit(77)


def ranc(binary, *args):
    out = subprocess.run([binary, *args], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"ranc {' '.join(args)} failed ({out.returncode}):\n{out.stderr}")
    return out.stdout


def export(binary, spec, ran):
    xml = ranc(binary, "export", spec, ran, "--format", "btcpp")
    rows = [json.loads(line) for line in ranc(binary, "export", spec, ran, "--format", "states").splitlines()]
    return xml, rows


class Harness:
    """A factory with the spec's actions registered as stateful nodes that record each tick."""

    def __init__(self, xml, actions):
        self.factory = bt.BehaviorTreeFactory()
        self.ticked = []
        for a in actions:
            self.factory.register_simple_stateful_action(
                a,
                lambda node, a=a: self._record(a),
                lambda node, a=a: self._record(a),
                lambda node: None,
            )
        self.blackboard = bt.Blackboard.create()
        self.tree = None
        self.xml = xml

    def _record(self, action):
        self.ticked.append(action)
        return bt.NodeStatus.RUNNING

    def set_state(self, row):
        for name, value in row["blackboard"].items():
            self.blackboard.set_int(name, value)
        if self.tree is None:
            self.tree = self.factory.create_tree_from_text(self.xml, self.blackboard)

    def tick(self):
        self.ticked = []
        status = self.tree.tick_once()
        return status, list(self.ticked)


def expected(row):
    if row["goal"]:
        return ("SUCCESS", [])
    if row["fires"] is None:
        return ("FAILURE", [])
    return ("RUNNING", [row["fires"]["action"]])


def got(status, ticked):
    return (str(status).split(".")[-1], ticked)


def check_pair(binary, spec, ran, label, seed, runs, steps):
    xml, rows = export(binary, spec, ran)
    by_index = {r["index"]: r for r in rows}
    actions = sorted({a for r in rows if r["fires"] for a in [r["fires"]["action"]]} | actions_of(xml))
    h = Harness(xml, actions)
    # 1. Every state, from a halted tree.
    for row in rows:
        h.set_state(row)
        h.tree.halt_tree()
        result = got(*h.tick())
        if result != expected(row):
            print(f"MISMATCH in {label}, state {row['index']} {row['values']}: ranc {expected(row)}, BehaviorTree.CPP {result}")
            return None
    # 2. Closed loop with a toy plant that follows the spec.
    rng = random.Random(seed)
    ticks = 0
    for _ in range(runs):
        row = rng.choice(rows)
        h.set_state(row)
        h.tree.halt_tree()
        for _ in range(steps):
            h.set_state(row)
            result = got(*h.tick())
            ticks += 1
            if result != expected(row):
                print(f"MISMATCH in {label} (closed loop), state {row['index']} {row['values']}: ranc {expected(row)}, BehaviorTree.CPP {result}")
                return None
            if row["fires"] is None or not row["fires"]["successors"]:
                break
            row = by_index[rng.choice(row["fires"]["successors"])]
    return len(rows), ticks


def actions_of(xml):
    # The TreeNodesModel lists every action of the spec.
    out = set()
    for part in xml.split('<Action ID="')[1:]:
        out.add(part.split('"')[0])
    return out


def main(argv):
    binary = argv[1]
    args = argv[2:]
    n_random = 0
    if "--random" in args:
        k = args.index("--random")
        n_random = int(args[k + 1])
        args = args[:k] + args[k + 2:]
    pairs = [(args[i], args[i + 1], f"{args[i]} with {args[i + 1]}") for i in range(0, len(args), 2)]
    n_states = n_ticks = n_pairs = 0
    with tempfile.TemporaryDirectory() as tmp:
        seed = 0
        made = 0
        while made < n_random:
            spec = os.path.join(tmp, f"random{seed}.bnet")
            ran = os.path.join(tmp, f"random{seed}.ran.json")
            out = subprocess.run([binary, "gen", "random", str(seed), "--ran", ran], capture_output=True, text=True)
            seed += 1
            if out.returncode != 0:
                continue  # a spec that leaves no state: the generator says so
            with open(spec, "w") as f:
                f.write(out.stdout)
            pairs.append((spec, ran, f"random spec and network {seed - 1}"))
            made += 1
        for k, (spec, ran, label) in enumerate(pairs):
            r = check_pair(binary, spec, ran, label, seed=k, runs=20, steps=50)
            if r is None:
                return 1
            n_states += r[0]
            n_ticks += r[1]
            n_pairs += 1
    print(f"BehaviorTree.CPP agrees with ranc on {n_pairs} networks: {n_states} states, {n_ticks} closed-loop ticks")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
