# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
A sample's case values: the draws as the engine's per-sample arrays, checked.

sample_values turns a block of draws into the start states, mass properties, aero
scales and offsets (and drags, for a coast per sample) that the maps' engine takes;
check_values refuses what the theory or a vehicle file would refuse; sample_case
builds one sample's own scalar Case, for brute-force checks against predict().
"""

from dataclasses import replace

import numpy as np

from yaw_predictor.analysis.dispersion.spec import TRAJECTORY_KEYS, YAW_KEYS
from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import check_start_state
from yaw_predictor.flight.trajectory import BallisticCoast, StraightPath
from yaw_predictor.flight.vehicle import AERO_KEYS, Coefficient, MASS_KEYS, Vehicle


def sample_values(job, d):
    """
    Turn draws d (m, parameters) into the engine's per-sample arrays (a dict).

    Keys: altitude0, speed0, gamma0 (rad), roll_rate0, xi0, xi_rate0 (rad, rad/s), props
    (m, 5) or (1, 5), aero_scale, aero_offset (5, m) or (5, 1), drags (3, m) or None.
    """
    m = len(d)
    col = {p.field: d[:, j] for j, p in enumerate(job.spec.parameters)}
    pars = {p.field: p for p in job.spec.parameters}

    def start(name):
        return col.get(name, np.full(m, float(job.start[name])))
    out = {'altitude0': start('altitude0'), 'speed0': start('speed0'),
           'gamma0': np.radians(start('gamma_deg')), 'roll_rate0': start('roll_rate0')}
    yaw = {k: col.get(f'initial_yaw.{k}') for k in YAW_KEYS}
    beta = np.radians(yaw['beta_deg']) if yaw['beta_deg'] is not None else job.xi0.real
    alpha = np.radians(yaw['alpha_deg']) if yaw['alpha_deg'] is not None else job.xi0.imag
    out['xi0'] = beta + 1j * alpha
    rb, ra = yaw['beta_rate_deg_s'], yaw['alpha_rate_deg_s']
    out['xi_rate0'] = ((np.radians(rb) if rb is not None else job.xi_rate0.real)
                       + 1j * (np.radians(ra) if ra is not None else job.xi_rate0.imag))
    props = job.vehicle.mass_props[None]
    if any(f'vehicle.{k}' in col for k in MASS_KEYS):
        props = np.repeat(props, m, axis=0)
        for i, k in enumerate(MASS_KEYS):
            if f'vehicle.{k}' in col:
                props[:, i] = col[f'vehicle.{k}']
    out['props'] = props
    scale, offset = np.ones((len(AERO_KEYS), 1)), np.zeros((len(AERO_KEYS), 1))
    if any(f'vehicle.aero.{k}' in col for k in AERO_KEYS):
        scale, offset = np.repeat(scale, m, axis=1), np.repeat(offset, m, axis=1)
        for i, k in enumerate(AERO_KEYS):
            p = pars.get(f'vehicle.aero.{k}')
            if p is None:
                continue
            x = col[p.field]
            if not p.table:
                scale[i], offset[i] = 0.0, x      # a constant: the drawn value itself
            elif p.rel:
                scale[i] = x
            else:
                offset[i] = x
    out['aero_scale'], out['aero_offset'] = scale, offset
    out['drags'] = None
    if job.coasts:
        j = AERO_KEYS.index('CD')
        out['drags'] = np.stack([np.broadcast_to(props[:, 0] / (2.0 * props[:, 2]), (m,)),
                                 np.broadcast_to(scale[j], (m,)),
                                 np.broadcast_to(offset[j], (m,))])
    return out


def check_values(job, v, first):
    """Refuse draws the theory or the vehicle file would refuse; InputError naming the key."""
    keys = {f: f'trajectory.{k}' for k, f in TRAJECTORY_KEYS[job.model].items()}
    check_start_state(job.model, job.until_altitude,
                      {f: f'dispersion.{keys[f]}: a sample' for f in
                       ('altitude0', 'speed0', 'gamma_deg')},
                      v['altitude0'], v['speed0'], np.degrees(v['gamma0']))
    for i, k in enumerate(MASS_KEYS):
        bad = np.nonzero(~(v['props'][:, i] > 0))[0]
        if len(bad):
            raise InputError(f'dispersion.vehicle.{k}: sample {first + bad[0]} drew '
                             f'{v["props"][bad[0], i]:g}, must be positive (narrow the '
                             'distribution)')
    j = AERO_KEYS.index('CD')
    cd = job.vehicle.aero['CD'].value
    low = (v['aero_scale'][j][:, None] * cd[None, :] + v['aero_offset'][j][:, None]).min(axis=1)
    bad = np.nonzero(~(low >= 0))[0]
    if len(bad):
        raise InputError(f'dispersion.vehicle.aero.CD: sample {first + bad[0]} drew a '
                         f'negative drag coefficient ({low[bad[0]]:g}); narrow the '
                         'distribution')


def sample_case(case, job, d, i):
    """Return the scalar Case of sample i (draws d[i]) for predict() (brute-force checks)."""
    v = sample_values(job, d[i:i + 1])
    veh = case.vehicle
    aero = dict(veh.aero)
    for j, k in enumerate(AERO_KEYS):
        sc, off = float(v['aero_scale'][j, 0]), float(v['aero_offset'][j, 0])
        if (sc, off) != (1.0, 0.0):
            c = aero[k]
            aero[k] = Coefficient(value=sc * c.value + off, mach=c.mach)
    props = v['props'][0]
    veh = Vehicle(veh.name, *(float(x) for x in props), aero)
    h0, v0 = float(v['altitude0'][0]), float(v['speed0'][0])
    g0, p0 = float(v['gamma0'][0]), float(v['roll_rate0'][0])
    if job.model == 'straight':
        path = StraightPath(h0, v0, g0, p0, case.until_altitude)
    else:
        path = BallisticCoast(veh, case.atmosphere, h0, v0, g0, p0, spin=case.path.spin,
                              until_altitude=case.until_altitude,
                              roll_decay_time=case.path.roll_decay_time)
    return replace(case, name=f'{case.name} [sample {i}]', vehicle=veh, path=path,
                   xi0=complex(np.ravel(v['xi0'])[0]),
                   xi_rate0=complex(np.ravel(v['xi_rate0'])[0]))
