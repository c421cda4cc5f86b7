"""Runs inside the interpreter embedded in tacood: one call per SUMO step returns every object's
state, so the Rust side crosses the Python boundary once per step, not once per attribute."""
import libsumo as ls

_static = {}


def start(args):
    ls.start(args)


def close():
    try:
        ls.close()
    except Exception:
        pass


def _vehicle_static(v):
    st = _static.get(v)
    if st is None:
        st = (ls.vehicle.getVehicleClass(v), ls.vehicle.getTypeID(v), ls.vehicle.getLength(v),
              ls.vehicle.getWidth(v), ls.vehicle.getHeight(v))
        _static[v] = st
    return st


def _person_static(p):
    key = "person:" + p
    st = _static.get(key)
    if st is None:
        st = ("pedestrian", ls.person.getTypeID(p), ls.person.getLength(p), ls.person.getWidth(p),
              ls.person.getHeight(p))
        _static[key] = st
    return st


def step(with_persons):
    """Advance one step; return (time, objects, events).

    objects: (id, vclass, type, length, width, height, x, y, z, angle_deg, speed, slope_deg)
    with (x, y, z) the front bumper as SUMO reports it."""
    ls.simulationStep()
    t = ls.simulation.getTime()
    out = []
    veh = ls.vehicle
    for v in veh.getIDList():
        vc, ty, le, wi, he = _vehicle_static(v)
        x, y, z = veh.getPosition3D(v)
        out.append((v, vc, ty, le, wi, he, x, y, z, veh.getAngle(v), veh.getSpeed(v), veh.getSlope(v)))
    if with_persons:
        per = ls.person
        for p in per.getIDList():
            vc, ty, le, wi, he = _person_static(p)
            x, y, z = per.getPosition3D(p)
            out.append((p, vc, ty, le, wi, he, x, y, z, per.getAngle(p), per.getSpeed(p), per.getSlope(p)))
    sim = ls.simulation
    events = (list(sim.getDepartedIDList()), list(sim.getArrivedIDList()),
              list(sim.getStartingTeleportIDList()), list(sim.getEndingTeleportIDList()),
              list(sim.getCollidingVehiclesIDList()))
    return t, out, events


def vehicle_back_centre(v):
    """SUMO's own geometry for a vehicle on a lane: front from getPosition, back from the lane
    shape at (lane position - length). Used by tests to check our box conversion.
    None where the back is not on the same lane (junction lanes, just departed)."""
    edge = ls.vehicle.getRoadID(v)
    lane = ls.vehicle.getLaneIndex(v)
    pos = ls.vehicle.getLanePosition(v)
    length = ls.vehicle.getLength(v)
    if edge.startswith(":") or pos < length:
        return None
    fx, fy = ls.vehicle.getPosition(v)
    bx, by = ls.simulation.convert2D(edge, pos - length, lane)
    return (fx, fy, bx, by, pos, length, edge)


def take_control(v):
    """The loop's controller drives `v` from now on: speed mode 32 (none of SUMO's own checks,
    so a commanded speed is applied as it is, not capped at SUMO's safe speed) and lane-change
    mode 0 (no lane changes of its own)."""
    ls.vehicle.setSpeedMode(v, 32)
    ls.vehicle.setLaneChangeMode(v, 0)


def set_speed(v, speed):
    ls.vehicle.setSpeed(v, speed)


def slow_down(v, speed, duration):
    ls.vehicle.slowDown(v, speed, duration)


_route_len = {}


def view(v):
    """What a controller of `v` may know besides its detections: (speed, allowed speed, distance
    driven, route length, distance to the next traffic light or -1, its state or '').
    None when `v` is not in the network."""
    try:
        speed = ls.vehicle.getSpeed(v)
    except ls.TraCIException:
        return None
    if speed < -1e9:
        return None
    veh = ls.vehicle
    driven = veh.getDistance(v)
    route = veh.getRoute(v)
    key = (v, tuple(route))
    total = _route_len.get(key)
    if total is None:
        last = route[-1]
        remaining = veh.getDrivingDistance(v, last, ls.lane.getLength(last + "_0"))
        total = driven + remaining if remaining >= 0 else -1.0
        _route_len[key] = total
    tls = veh.getNextTLS(v)
    d, state = (tls[0][2], tls[0][3]) if tls else (-1.0, "")
    return (speed, veh.getAllowedSpeed(v), driven, total, d, state)
