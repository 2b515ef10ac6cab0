"""A deliberately plain reference of Algorithm 4: one robot at a time, one neighbour at a time.

No numpy beyond the random draws (the same draws, in the same order, as
``TargetTrackingModel``) and the framework's trait-law functions: loops and ``math`` only,
so that it reads as the paper's pseudocode and can be trusted line by line. Every Reading
field has code here; tests/models/test_tracking_reference.py steps each option in lock
with the compiled kernel (``step_in_lock_step`` in tests/models/tracking_reference.py).
"""

from __future__ import annotations

import math

import numpy as np

from abm.traits import adapt_traits, normalize_traits
from models.tracking.kernel import F_HAS_PREV, HOME_TOL
from models.tracking.model import READINGS, SHOT_MODELS, TABLE5, Reading, trait_law


class ReferenceTracking:
    """Same parameters as TargetTrackingModel (seed instead of rng); ``step()`` is one
    step of Algorithm 4, ``run()`` a whole mission, ``load_state(model)`` copies a model's."""

    def __init__(
        self,
        n_robots=20,
        n_courageous=0,
        eta=0.01,
        shot_model="eq46",
        target_distance=(10.0, 40.0),
        target_sigma=(15.0, 25.0),
        max_seconds=1000,
        reading="calibrated",
        seed=0,
    ):
        rd = READINGS[reading] if isinstance(reading, str) else reading
        if not isinstance(rd, Reading):
            raise TypeError(f"reading must be a preset name or a Reading; got {reading!r}")
        self.rd, self.n, self.eta, self.max_seconds = rd, n_robots, eta, max_seconds
        self.law = trait_law(rd, eta)  # only its step rule (eq. 26 / 45) is used here
        self.f, self.c = SHOT_MODELS[shot_model]
        self.rng = np.random.default_rng(seed)
        distance = float(self.rng.uniform(*target_distance))
        angle = float(self.rng.uniform(0.0, 2.0 * math.pi))
        self.sigma_t = float(self.rng.uniform(*target_sigma))
        self.tx, self.ty = distance * math.cos(angle), distance * math.sin(angle)
        self.K = 100.0 / (self.sigma_t * math.sqrt(2 * math.pi))
        traits = normalize_traits(self.rng.random((n_robots, 3)))
        if rd.courageous_pick == "random":
            brave = self.rng.choice(n_robots, n_courageous, replace=False).tolist()
        else:
            brave = list(range(n_courageous))
        self.brave = set(brave)
        self.traits = [
            [1.0, 0.0, 0.0] if i in self.brave else list(map(float, traits[i]))
            for i in range(n_robots)
        ]
        self.x = [0.0] * n_robots
        self.y = [0.0] * n_robots
        self.state = ["waiting"] * n_robots
        self.f_max = [0.0] * n_robots
        self.prev_reward = [None] * n_robots
        self.track = [[] for _ in range(n_robots)]
        self.shots = []  # (robot index, step, x, y, traits before the bump)
        self.capped = []
        self.steps = 0
        self.running = True
        self.total_time = None
        self.sigma_r = rd.robot_sigma
        self.amp_r = 1.0 / (self.sigma_r * math.sqrt(2 * math.pi))
        self.g_max = self.amp_r * math.exp(-0.5) / self.sigma_r
        self.floor_r = rd.gradient_floor * self.g_max
        self.floor_t = rd.gradient_floor * self.K * math.exp(-0.5) / self.sigma_t
        self.launch(0)

    # ---- fields, one source at a time ----
    def target_grad(self, px, py):
        t = self.K * math.exp(-((px - self.tx) ** 2 + (py - self.ty) ** 2) / (2 * self.sigma_t**2))
        return t, -(px - self.tx) / self.sigma_t**2 * t, -(py - self.ty) / self.sigma_t**2 * t

    def is_neighbour(self, state):
        if self.rd.neighbours == "active":
            return state == "active"
        return state in ("waiting", "active")

    def seen(self):
        """The others' positions and states a robot's sums read: now (sequential) or at
        the step's start (Reading.robot_updates "synchronous")."""
        return (
            self.start if self.rd.robot_updates == "synchronous" else (self.x, self.y, self.state)
        )

    def robots_field(self, i, px, py):
        """sum_j R_j(p) and sum_j grad R_j(p) over i's neighbours.  # eq. (38)"""
        xs, ys, states = self.seen()
        f = gx = gy = 0.0
        for j in range(self.n):
            if j == i or not self.is_neighbour(states[j]):
                continue
            r = self.amp_r * math.exp(
                -((px - xs[j]) ** 2 + (py - ys[j]) ** 2) / (2 * self.sigma_r**2)
            )
            f += r
            gx += -(px - xs[j]) / self.sigma_r**2 * r
            gy += -(py - ys[j]) / self.sigma_r**2 * r
        return f, gx, gy

    def launch(self, k):
        if k < self.n and k < self.max_seconds:
            self.state[k] = "active"
            if self.rd.return_path == "retrace":
                self.track[k] = [(self.x[k], self.y[k])]

    # ---- the algorithm ----
    def step(self):
        self.steps += 1
        draws = self.rng.random((self.n, 2))
        self.start = (list(self.x), list(self.y), list(self.state))
        for i in range(self.n):
            if self.state[i] == "active":
                self.explore(i, float(draws[i, 0]), float(draws[i, 1]))
            elif self.state[i] == "returning":
                self.head_home(i)
        self.launch(self.steps)
        if all(s == "home" for s in self.state) or self.steps >= self.max_seconds:
            self.running = False
            self.total_time = self.steps
            for i in range(self.n):
                if self.state[i] == "active":
                    self.state[i] = "home"
                    self.capped.append(i)

    def explore(self, i, draw_action, draw_shot):
        rd = self.rd
        px, py = self.x[i], self.y[i]
        g1, g2, g3 = self.traits[i]
        t, tgx, tgy = self.target_grad(px, py)
        r, rgx, rgy = self.robots_field(i, px, py)
        self.sense(i, t, r)
        s = -1.0 if rd.robot_sign == "minus" else 1.0
        vx, vy = tgx + s * rgx, tgy + s * rgy  # eq. (39), the robots' term signed
        nv = math.hypot(vx, vy)
        ux, uy = (vx / nv, vy / nv) if nv > self.floor_r else (0.0, 0.0)
        p1 = self.p_high(i, t, tgx, tgy, rgx, rgy, g1, g2, g3)
        e1 = tgx * ux + tgy * uy
        e2 = rgx * ux + rgy * uy
        if rd.reward_scale != "raw":
            nt, nr = math.hypot(tgx, tgy), math.hypot(rgx, rgy)
            e1 = e1 / nt if nt > self.floor_t else 0.0
            e2 = e2 / nr if nr > self.floor_r else 0.0
        e3 = []
        for sign in (1.0, -1.0):
            dx, dy = sign * ux, sign * uy
            if nv > self.floor_r:
                f, fx, fy = self.robots_field(i, px + dx, py + dy)
                if rd.e3_form == "dot":
                    val, peak = fx * dx + fy * dy, self.g_max
                elif rd.e3_form == "norm":
                    val, peak = math.hypot(fx, fy), self.g_max
                else:  # "field"
                    val, peak = f, self.amp_r
                e3.append(val / peak if rd.reward_scale != "raw" else val)
            else:
                e3.append(0.0)
        j_up = g1 * e1 + g2 * e2 + g3 * e3[0]
        j_down = g1 * -e1 + g2 * -e2 + g3 * e3[1]
        (a11, a12), (a21, a22) = TABLE5
        if rd.utility_form == "product":
            u_up = (a11 * p1 + a12 * (1 - p1)) * j_up
            u_down = (a21 * p1 + a22 * (1 - p1)) * j_down
        else:  # "additive"
            u_up = (a11 * p1 + a12 * (1 - p1)) + j_up
            u_down = (a21 * p1 + a22 * (1 - p1)) + j_down
        p_up = 1.0 / (1.0 + math.exp(-(u_up - u_down)))  # eq. (43)
        uphill = draw_action < p_up
        reward = [e1, e2, e3[0]] if uphill else [-e1, -e2, e3[1]]
        # steps 12-13: this robot's traits adapt now (no one else reads them)
        prev = self.prev_reward[i]
        if i not in self.brave and (prev is not None or not rd.skip_first_update):
            prev = prev or [0.0, 0.0, 0.0]
            delta = [reward[k] - prev[k] for k in range(3)]
            # eq. (26) or (45): the framework's law the model hands its kernel
            step = self.law.delta_step(np.array(delta), np.array(reward))
            self.traits[i] = adapt_traits(
                np.array(self.traits[i]), step, self.eta, normalize=rd.renormalise
            ).tolist()
        self.prev_reward[i] = reward
        # steps 14-15
        if not rd.shot_after_move:
            if draw_shot < self.p_shot(i, px, py, tgx, tgy, rgx, rgy):
                return self.shoot(i, px, py)
        sign = 1.0 if uphill else -1.0
        self.x[i] = px + sign * ux * rd.speed
        self.y[i] = py + sign * uy * rd.speed
        if self.track[i]:
            self.track[i].append((self.x[i], self.y[i]))
        if rd.shot_after_move:
            nx, ny = self.x[i], self.y[i]
            if rd.shot_form == "field":
                p = self.p_shot(i, nx, ny, 0.0, 0.0, 0.0, 0.0)
            else:
                t2, ax, ay = self.target_grad(nx, ny)
                r2, bx, by = self.robots_field(i, nx, ny)
                self.sense(i, t2, r2)
                p = self.p_shot(i, nx, ny, ax, ay, bx, by)
            if draw_shot < p:
                self.shoot(i, nx, ny)

    def sense(self, i, t, r):
        """F_max, "the maximum field found so far" (eq. 41): of the target's field T alone
        (Reading.f_max_field "target") or of the total T + sum_j R_j ("total")."""
        field = t + r if self.rd.f_max_field == "total" else t
        self.f_max[i] = max(self.f_max[i], field)

    def p_high(self, i, t, tgx, tgy, rgx, rgy, g1, g2, g3):
        """P(theta1), truncated to [0, 1]; 0 before the traits while F_max is 0."""
        if self.f_max[i] <= 0:
            ratio = 0.0
        elif self.rd.p_high_form == "field":
            ratio = t / self.f_max[i]  # eq. (33), sigma of eq. (34)
        else:  # eq. (41): "as-written" and "minus" subtract the robots, "plus" adds them
            s = 1.0 if self.rd.robot_sign == "plus" else -1.0
            ratio = math.hypot(tgx + s * rgx, tgy + s * rgy) / self.f_max[i]
        return min(max(ratio - g1 + g2 + g3, 0.0), 1.0)

    def p_shot(self, i, px, py, tgx, tgy, rgx, rgy):
        if self.rd.shot_form == "field":
            p = self.f * self.target_grad(px, py)[0] / self.K
        elif self.f_max[i] <= 0:
            return 0.0
        else:
            p = self.f * math.hypot(tgx - self.c * rgx, tgy - self.c * rgy) / self.f_max[i]
        if self.rd.shielding > 0:  # the other active robots within 2 sigma_R of the point
            xs, ys, _ = self.seen()
            radius = self.rd.shield_radius * self.sigma_r
            near = sum(
                1
                for j in range(self.n)
                if j != i
                and self.state[j] == "active"
                and math.hypot(xs[j] - px, ys[j] - py) < radius
            )
            p /= 1 + self.rd.shielding * near
        return p

    def shoot(self, i, px, py):
        self.state[i] = "returning"
        self.shots.append((i, self.steps, px, py, list(self.traits[i])))
        if i not in self.brave:
            g = list(self.traits[i])
            g[1] += self.rd.fear_bump
            self.traits[i] = normalize_traits(np.array(g)).tolist() if self.rd.renormalise else g

    def head_home(self, i):
        if self.track[i]:
            self.track[i].pop()
            nx, ny = self.track[i][-1] if self.track[i] else (0.0, 0.0)
            if math.hypot(nx, ny) <= HOME_TOL * self.rd.speed:  # on the base: home
                nx, ny = 0.0, 0.0
        else:
            dx, dy = -self.x[i], -self.y[i]
            d = math.hypot(dx, dy)
            s = self.rd.speed
            nx, ny = (
                (0.0, 0.0)
                if d <= s * (1 + HOME_TOL)
                else (self.x[i] + dx / d * s, self.y[i] + dy / d * s)
            )
        self.x[i], self.y[i] = nx, ny
        if nx == 0.0 and ny == 0.0:
            self.track[i] = []
            self.state[i] = "home"

    def run(self):
        while self.running:
            self.step()
        return self

    def load_state(self, model):
        """Copy a TargetTrackingModel's full state (and its generator) into this reference."""
        self.x = model.space.agent_positions[:, 0].tolist()
        self.y = model.space.agent_positions[:, 1].tolist()
        self.traits = model.traits.tolist()
        self.state = [str(r.state) for r in model.robots]
        self.f_max = [r.f_max for r in model.robots]
        sw = model.swarm
        self.prev_reward = [
            sw.prev_rewards[i].tolist() if sw.flags[i, F_HAS_PREV] else None for i in range(self.n)
        ]
        self.track = [[(z.real, z.imag) for z in r.track] for r in model.robots]
        self.steps = model.steps
        if self.steps == 0:  # the model's first launch is an event still pending at time 0
            self.launch(0)
        self.rng.bit_generator.state = model.rng.bit_generator.state
