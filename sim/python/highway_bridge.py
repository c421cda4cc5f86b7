"""Runs inside the interpreter embedded in tacood: highway-env stepped one simulation frame per
call, each frame's state returned as ONE numpy array, so the Rust side crosses the Python
boundary once per step, not once per vehicle attribute.

highway-env's own `env.step(action)` simulates `simulation_frequency // policy_frequency`
frames with one decision of the ego at the first, then runs the environment's per-decision
hooks (intersection-v1 clears and spawns vehicles there). `step` splits that into frames: the
same calls in the same order, the hooks after the last frame of each decision period (through
`env.step` itself, shortened to that one frame), so an uncontrolled run is the trajectory of
`env.step(idle)`. Commands from tacood's controller override a vehicle's action between
`road.act()` and `road.step()`, the way `ego.action = {...}` drives it.
"""
import importlib.metadata
import json
import warnings

import numpy as np

# Columns of a step's array, one row per vehicle (the order of `road.vehicles`).
COLUMNS = ("id", "x", "y", "heading", "speed", "length", "width", "crashed", "controlled")



class ScenarioError(Exception):
    """A problem with the scenario's `traffic` section (the message names the field)."""


class _Bridge:
    def __init__(self, env_id, config, seed, frequency, env_root="the project environment"):
        warnings.filterwarnings("ignore")
        try:
            import gymnasium as gym
            import highway_env  # noqa: F401  (registers the environments)
        except ImportError as e:
            raise ScenarioError("traffic.engine: highway-env cannot be imported from the Python environment "
                         "%s (%s: %s); it is pinned in python/requirements.txt, which a fresh "
                         "environment installs" % (env_root, type(e).__name__, e))
        # gymnasium's logger re-enables its deprecation notices on import (merge-v0's "out of
        # date"): the scenario names its version on purpose.
        warnings.filterwarnings("ignore")

        known = sorted(k for k, s in gym.registry.items()
                       if str(getattr(s, "entry_point", "")).startswith("highway_env"))
        if env_id not in known:
            raise ScenarioError("traffic.env: unknown highway-env environment `%s` (highway-env %s has: %s)"
                         % (env_id, importlib.metadata.version("highway-env"), ", ".join(known)))
        spec = gym.registry[env_id]
        cls = gym.envs.registration.load_env_creator(spec.entry_point)
        defaults = cls.default_config()
        for key in config:
            if key not in defaults:
                raise ScenarioError("traffic.config.%s: not a configuration key of %s (its keys: %s)"
                             % (key, env_id, ", ".join(sorted(defaults))))
        given = config.get("simulation_frequency")
        if given is not None and given != frequency:
            raise ScenarioError("traffic.config.simulation_frequency: %s Hz disagrees with traffic.step_length"
                         " (%s Hz); set only traffic.step_length" % (given, frequency))
        cfg = dict(config)
        cfg["simulation_frequency"] = frequency
        try:
            env = gym.make(env_id, config=cfg, render_mode=None)
            env.reset(seed=seed)
        except Exception as e:  # highway-env does not type-check its config: report what broke
            raise ScenarioError("traffic.config: %s could not start with this config: %s: %s"
                         % (env_id, type(e).__name__, e))
        self.env = env.unwrapped
        u = self.env
        self.dt = 1.0 / frequency
        policy = u.config["policy_frequency"]
        if not (policy > 0 and frequency % policy == 0):
            raise ScenarioError("traffic.config.policy_frequency: %s Hz must divide the simulation "
                         "frequency (%s Hz, 1/traffic.step_length)" % (policy, frequency))
        self.period = int(frequency // policy)
        self.idle = _idle_action(u.action_type, u.action_space)
        self.ids = {}       # vehicle object -> id, in order of first appearance
        self.vehicles = {}  # id -> vehicle object
        for v in u.controlled_vehicles:
            self._id(v)
        self.controlled = set()   # ids handed to tacood's controller
        self.commands = {}        # id -> ("speed", v) | ("slow", v, remaining seconds)
        self.driven = {}
        # The controller's action goes in after road.act() decided everyone's, before road.step().
        road = u.road
        original = road.step

        def step_with_commands(dt, _original=original):
            self._apply_commands()
            _original(dt)
        road.step = step_with_commands

    def close(self):
        try:
            self.env.close()
        except Exception:
            pass

    def _id(self, v):
        i = self.ids.get(v)
        if i is None:
            i = len(self.ids)
            self.ids[v] = i
            self.vehicles[i] = v
        return i

    def _by_id(self, i):
        v = self.vehicles.get(i)
        return v if v is not None and v in self.env.road.vehicles else None

    def _apply_commands(self):
        for i, cmd in self.commands.items():
            v = self._by_id(i)
            if v is None:
                continue
            if cmd[0] == "speed":
                a = (cmd[1] - v.speed) / self.dt
            else:
                target, remaining = cmd[1], cmd[2]
                a = (target - v.speed) / max(remaining, self.dt)
                self.commands[i] = ("slow", target, remaining - self.dt)
            steering = v.action.get("steering", 0.0) if isinstance(v.action, dict) else 0.0
            v.action = {"acceleration": float(a), "steering": float(steering)}
        # A finished slow-down hands the vehicle back to its own driver (as SUMO's slowDown).
        for i in [i for i, c in self.commands.items() if c[0] == "slow" and c[2] <= 1e-9]:
            del self.commands[i]

    def frame(self):
        u = self.env
        last = (u.steps + 1) % self.period == 0
        if last:
            # env.step itself, shortened to this one frame (its clock advances by one frame),
            # so the hooks run after it as they do after a full env.step. It repeats the idle
            # decision, which changes nothing: road.act() recomputes every action from the
            # same targets (the reference test checks the trajectories are highway-env's own).
            policy = u.config["policy_frequency"]
            u.config["policy_frequency"] = u.config["simulation_frequency"]
            try:
                u.step(self.idle)
            finally:
                u.config["policy_frequency"] = policy
        else:
            if u.steps % self.period == 0 and self.idle is not None:
                u.action_type.act(self.idle)
            u.road.act()
            u.road.step(self.dt)
            u.steps += 1
            u.time += self.dt
        return self.state()

    def state(self):
        u = self.env
        vs = u.road.vehicles
        ego = set(u.controlled_vehicles)
        out = np.empty((len(vs), len(COLUMNS)), dtype=np.float64)
        for k, v in enumerate(vs):
            i = self._id(v)
            out[k] = (i, v.position[0], v.position[1], v.heading, v.speed, v.LENGTH, v.WIDTH,
                      float(v.crashed), float(v in ego))
            self.driven[i] = self.driven.get(i, 0.0) + abs(v.speed) * self.dt
        return out

    def take_control(self, i):
        v = self._require(i)
        self.controlled.add(i)
        # No lane changes of its own (MOBIL in IDMVehicle); its lane keeping still steers.
        if hasattr(v, "enable_lane_change"):
            v.enable_lane_change = False

    def _require(self, i):
        v = self._by_id(i)
        if v is None:
            raise ScenarioError("vehicle %d is not on the road" % i)
        return v

    def set_speed(self, i, speed):
        self._require(i)
        self.commands[i] = ("speed", float(speed))

    def slow_down(self, i, speed, duration):
        self._require(i)
        self.commands[i] = ("slow", float(speed), float(duration))

    def view(self, i):
        v = self._by_id(i)
        if v is None:
            return None
        lane = getattr(v, "lane", None)
        limit = getattr(lane, "speed_limit", None)
        return (float(v.speed), float(limit) if limit is not None else -1.0,
                float(self.driven.get(i, 0.0)))

    def statics(self, spacing, margin):
        """Lane centre lines sampled every `spacing` m, kept within `margin` m of the vehicles'
        starting positions (highway-v0's lanes are 10 km long), as runs of at least two points
        with the lane's width; and the road's static objects (x, y, heading, length, width)."""
        pos = np.array([v.position for v in self.env.road.vehicles], dtype=np.float64)
        lo, hi = pos.min(axis=0) - margin, pos.max(axis=0) + margin
        lanes = []
        for lane in self.env.road.network.lanes_list():
            n = max(1, int(np.ceil(lane.length / spacing)))
            run = []
            for k in range(n + 1):
                p = lane.position(lane.length * k / n, 0.0)
                if np.all(p >= lo) and np.all(p <= hi):
                    run.append((float(p[0]), float(p[1])))
                    continue
                if len(run) >= 2:
                    lanes.append((run, float(lane.width_at(0.0))))
                run = []
            if len(run) >= 2:
                lanes.append((run, float(lane.width_at(0.0))))
        objects = [(float(o.position[0]), float(o.position[1]), float(o.heading),
                    float(o.LENGTH), float(o.WIDTH)) for o in self.env.road.objects]
        return lanes, objects


def _idle_action(action_type, space):
    """The action an uncontrolled ego takes at every decision: IDLE of a meta-action space, the
    centre of a continuous one (no acceleration, no steering), else none."""
    idx = getattr(action_type, "actions_indexes", None)
    if idx and "IDLE" in idx:
        return idx["IDLE"]
    shape = getattr(space, "shape", None)
    if shape:
        return np.zeros(shape, dtype=np.float32)
    return None


def start(env_id, config_json, seed, frequency, env_root):
    """The environment of a scenario, reset with its seed: a bridge object whose methods tacood
    calls (no module state: every source, and the world's look at the road, has its own)."""
    return _Bridge(env_id, json.loads(config_json), seed, frequency, env_root)


def reference(env_id, config_json, seed, frequency, decisions):
    """The states after each of `decisions` plain `env.step(idle)` calls, for the test that
    frame-by-frame stepping reproduces highway-env's own: a list of arrays (as `state`)."""
    b = _Bridge(env_id, json.loads(config_json), seed, frequency)
    out = []
    for _ in range(decisions):
        b.env.step(b.idle)
        out.append(b.state())
    return out
