//! One fixed tick of the world.

use glam::Vec3;
use parry3d::bounding_volume::Aabb;
use parry3d::math::Pose;
use parry3d::shape::HalfSpace;
use rapier3d::prelude::{Collider, ColliderHandle, ColliderSet, QueryFilter, SharedShape};

use super::car::Car;
use super::car_contact;
use super::contact::{self, Target};
use super::input::CarInput;
use super::motion::Motion;
use super::par_map::par_map;
use super::sim_world::{CarId, ContactImpulse, World, KIND_CAR, KIND_OBSTACLE};

/// Largest control-point movement before a car's collision hull is rebuilt, m.
const HULL_REFRESH_M: f32 = 0.01;
/// Ticks between hull rebuilds while a car is in contact.
const HULL_REFRESH_TICKS: u32 = 4;
/// Extra margin around a car's swept box in the broad-phase query, m.
const QUERY_MARGIN_M: f32 = 0.1;

/// What one tick did (for metrics and tests).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TickStats {
    /// Cars whose deformation ran substeps.
    pub deforming_cars: u32,
    /// Substeps run, summed over cars.
    pub substeps: u32,
    /// Control points in contact, summed over cars.
    pub contacts: u32,
    /// Control points whose quantised displacement changed.
    pub changed_points: u32,
    /// Collision hulls rebuilt.
    pub hulls_rebuilt: u32,
}

/// Broad-phase candidates of one car this tick.
#[derive(Default)]
struct Candidates {
    obstacles: Vec<usize>,
    cars: Vec<usize>,
    /// The car's swept box reaches the ground.
    ground: bool,
}

/// A car whose swept box comes this close to the ground tests its contact
/// samples against it (a roof landing after a roll), m.
const GROUND_MARGIN_M: f32 = 0.02;

impl World {
    /// Advances the world by one tick.
    ///
    /// Phases, in order:
    /// 1. inputs: sanitise and store each named car's input (others keep
    ///    theirs); wake cars asked to move;
    /// 2. broad phase: per awake car, obstacles, cars and the ground in its
    ///    swept box (by a linear scan while colliders added since the last
    ///    step are not yet in rapier's query tree);
    /// 3. islands: cars that may touch each other are solved together;
    /// 4. deformation: substeps of predict, solve, contacts, finish and
    ///    bottoming per island, coupled to the car bodies (islands in
    ///    parallel on up to [`World::threads`] threads, the same result);
    /// 5. wheels: ray-cast suspension, drive, brake and steer for cars whose
    ///    body is awake, after the contacts' impulses (so that brakes and
    ///    tyre friction hold a resting contact's steady push);
    /// 6. rigid bodies: one rapier step;
    /// 7. hulls: rebuild collision hulls that the points have left (built
    ///    on up to [`World::threads`] threads, applied in car order);
    /// 8. damage: quantise, record changes, put settled cars to sleep.
    pub fn step(&mut self, inputs: &[(CarId, CarInput)]) -> TickStats {
        let mut stats = TickStats::default();
        let dt = self.params.sim.dt;

        // 1. inputs
        for &(id, input) in inputs {
            if let Some(car) = self.cars.get_mut(id.0 as usize) {
                car.input = input.sanitised();
                if !car.input.is_idle() {
                    self.physics.bodies[car.body].wake_up(true);
                }
            }
        }

        // 2. broad phase
        let candidates = self.broad_phase(dt);

        // 3. islands
        let islands = self.islands(&candidates);

        // 4. deformation
        for car in &mut self.cars {
            car.impulse = ContactImpulse::default();
        }
        self.solve_islands(&islands, &candidates, &mut stats);

        // 5. wheels: after the contact impulses, so that the brakes and the
        // tyres' side friction see every push of this tick (before them, a
        // resting contact's steady push left a creep of one tick's push per
        // tick that the brakes never caught up with).
        for car in &mut self.cars {
            if self.physics.bodies[car.body].is_sleeping() {
                continue;
            }
            let p = &self.params;
            // Drive and brakes scale with the car's mass: every car
            // accelerates and stops alike (a 1,900 kg van on the reference
            // car's force crawled at 0.35 m/s a second).
            let scale = car.model.mass_kg / crate::mesh::DEFAULT_CAR_MASS_KG;
            for (w, wheel) in car.vehicle.wheels_mut().iter_mut().enumerate() {
                let front = w < 2;
                wheel.engine_force = if front {
                    0.0
                } else {
                    car.input.throttle * p.engine_force_n * scale
                };
                wheel.brake = car.input.brake * p.brake * scale;
                wheel.steering = if front {
                    car.input.steer * p.max_steer_rad
                } else {
                    0.0
                };
            }
            // A wheel stands on what is below it, never on an obstacle
            // that rises above its mount: once the structure in front of a
            // wheel is crushed, the wheel (fixed to the body) reaches the
            // wall, and its ray would take the wall's side for ground and
            // push the car back with the suspension's force (up to 40 kN a
            // wheel, whatever the car's mass). A low box or ramp step stays
            // drivable.
            let pose = *self.physics.bodies[car.body].position();
            let lowest_mount = (car.vehicle.wheels().iter())
                .map(|w| (pose * w.chassis_connection_point_cs).y)
                .fold(f32::INFINITY, f32::min);
            let below = |_: ColliderHandle, c: &Collider| {
                c.user_data >> 64 != KIND_OBSTACLE >> 64 || c.compute_aabb().maxs.y <= lowest_mount
            };
            let q = self.physics.broad_phase.as_query_pipeline_mut(
                self.physics.narrow_phase.query_dispatcher(),
                &mut self.physics.bodies,
                &mut self.physics.colliders,
                QueryFilter::exclude_dynamic()
                    .exclude_rigid_body(car.body)
                    .predicate(&below),
            );
            car.vehicle.update_vehicle(dt, q);
        }

        // 6. rigid bodies (this also refreshes the query tree). The substeps
        // integrated the positions of the cars they moved over this tick;
        // the wheels' impulses and gravity act on those cars' velocities
        // only, as XPBD's velocity pass does (applied to the positions as
        // well, the brakes would pull a car back over the distance a
        // contact's push moved it, and a braked car resting against a wall
        // would hold a push that never relaxes). The pose is placed so that
        // rapier's integration with the final velocities lands where the
        // substeps did, plus what rapier's own contacts add.
        let g = self.physics.gravity * dt;
        for car in &mut self.cars {
            let Some(end) = car.handed_back.take() else {
                continue;
            };
            let rb = &mut self.physics.bodies[car.body];
            let (lin, ang) = (rb.linvel() + g, rb.angvel());
            let rot = (glam::Quat::from_scaled_axis(-ang * dt) * end.rotation).normalize();
            rb.set_position(Pose::from_parts(end.translation - lin * dt, rot), false);
        }
        self.physics.step();
        self.queries_stale = false;

        // 7. hulls: chosen and applied in car order, built on the world's
        // threads (each hull is a function of its points alone).
        let mut rebuild: Vec<(usize, Vec<Vec3>)> = Vec::new();
        for (i, car) in self.cars.iter_mut().enumerate() {
            car.hull_age = car.hull_age.saturating_add(1);
            // While a car is being crushed its hull is rebuilt every few
            // ticks; once the contact ends, at once.
            if car.contacts > 0 && car.hull_age < HULL_REFRESH_TICKS {
                continue;
            }
            let moved = car
                .deform
                .positions()
                .iter()
                .zip(&car.hull_points)
                .any(|(p, h)| p.distance_squared(*h) > HULL_REFRESH_M * HULL_REFRESH_M);
            if !moved {
                continue;
            }
            // The hull follows the dent, but never below the undamaged
            // car's floor: a dent pushed downwards must not lift the car.
            let floor = car
                .model
                .control
                .rest
                .iter()
                .map(|p| p.y)
                .fold(f32::INFINITY, f32::min);
            let shape: Vec<Vec3> = car
                .deform
                .positions()
                .iter()
                .map(|p| Vec3::new(p.x, p.y.max(floor), p.z))
                .collect();
            rebuild.push((i, shape));
        }
        let hulls = par_map(&rebuild, self.threads, |(_, shape)| {
            SharedShape::convex_hull(shape)
        });
        for ((i, _), hull) in rebuild.iter().zip(hulls) {
            let car = &mut self.cars[*i];
            if let Some(hull) = hull {
                self.physics.colliders[car.collider].set_shape(hull);
                car.hull_points.copy_from_slice(car.deform.positions());
                car.hull_age = 0;
                stats.hulls_rebuilt += 1;
            }
        }

        // 8. damage
        self.tick += 1;
        let sim = self.params.sim;
        // Per car: (deformed this tick, shares an island with another car).
        // A car that shares an island is held to its body too: it may be
        // the one another car presses on, touching nothing itself.
        let mut solved = vec![(false, false); self.cars.len()];
        for island in &islands {
            for &i in island {
                solved[i] = (true, island.len() > 1);
            }
        }
        // Settling is judged over a window of `sleep_ticks`: a car settles
        // when neither its points nor (if it is in contact) its body have
        // moved further than the sleep speed allows over the window since it
        // began. A point pressed against a wall trembles by a fraction of a
        // millimetre from tick to tick, faster than the sleep speed but
        // going nowhere; a creep that goes somewhere restarts the window.
        let reach = sim.sleep_speed_m_s * dt * sim.sleep_ticks as f32;
        for (car, &(active, shared)) in self.cars.iter_mut().zip(&solved) {
            if car.asleep {
                continue;
            }
            if active {
                let disp: Vec<Vec3> = (car.deform.positions().iter())
                    .zip(car.deform.rest())
                    .map(|(p, r)| *p - *r)
                    .collect();
                stats.changed_points += car.damage.update(&disp, self.tick);
            }
            // A car on its wheels alone may drive on (its body is rapier's);
            // one in contact, or in an island with others, must also have
            // stopped (pressed against a wall or another car, braked).
            let pose = *self.physics.bodies[car.body].position();
            let radius = car.model.half_extents().length();
            let within = |anchor: &(Pose, Vec<Vec3>)| {
                let (start, points) = anchor;
                let turn = (pose.rotation * start.rotation.inverse()).to_scaled_axis();
                let points_still = (car.deform.positions().iter())
                    .zip(points)
                    .all(|(p, q)| p.distance_squared(*q) < reach * reach);
                let body_still = pose.translation.distance(start.translation) < reach
                    && turn.length() * radius < reach;
                points_still && ((car.contacts == 0 && !shared) || body_still)
            };
            match &car.settle_anchor {
                Some(anchor) if within(anchor) => car.settled_ticks += 1,
                _ => {
                    car.settle_anchor = Some((pose, car.deform.positions().to_vec()));
                    car.settled_ticks = 0;
                }
            }
        }
        // An island sleeps as a whole once every car in it has settled
        // (a car put to sleep alone would be woken by a settling neighbour
        // in its island, and the two would wake each other for ever).
        for island in &islands {
            if !(island.iter()).all(|&i| self.cars[i].settled_ticks >= sim.sleep_ticks) {
                continue;
            }
            for &i in island {
                let car = &mut self.cars[i];
                car.asleep = true;
                car.settle_anchor = None;
                car.deform.freeze();
                if car.contacts > 0 || island.len() > 1 {
                    // Resting contact: the body sleeps with the points, until
                    // input or a car coming near wakes it. Every body of a
                    // pile sleeps: one left awake (the car pressed on, which
                    // touches nothing itself) brought its island back into
                    // the solver each tick, woke the others with no velocity
                    // and started their settling again, for ever.
                    self.physics.bodies[car.body].sleep();
                }
            }
        }
        stats
    }

    /// Phase 3: candidates of every car whose body is awake; a sleeping car
    /// is found by the moving cars that come near it.
    fn broad_phase(&self, dt: f32) -> Vec<Candidates> {
        let mut out: Vec<Candidates> = (0..self.cars.len())
            .map(|_| Candidates::default())
            .collect();
        let query = self.physics.query_pipeline();
        for (i, car) in self.cars.iter().enumerate() {
            let rb = &self.physics.bodies[car.body];
            if rb.is_sleeping() {
                continue;
            }
            // The hull never goes below the undamaged floor, but a dent's
            // points may: the box covers both, so the ground is a candidate
            // as soon as any point could reach it.
            let hull = self.physics.colliders[car.collider].compute_aabb();
            let pose = rb.position();
            let (lo, hi) = car
                .deform
                .positions()
                .iter()
                .map(|p| pose.transform_point(*p))
                .fold((hull.mins, hull.maxs), |(lo, hi), p| (lo.min(p), hi.max(p)));
            let aabb = Aabb::new(lo, hi);
            let sweep = rb.linvel() * dt;
            let spin = rb.angvel().length() * dt * car.model.half_extents().length();
            let grow = Vec3::splat(QUERY_MARGIN_M + spin);
            let swept = Aabb::new(
                aabb.mins.min(aabb.mins + sweep) - grow,
                aabb.maxs.max(aabb.maxs + sweep) + grow,
            );
            out[i].ground = swept.mins.y < GROUND_MARGIN_M;
            let add = |c: &mut Candidates, data: u128| {
                let index = (data & u128::from(u64::MAX)) as usize;
                if data >> 64 == KIND_OBSTACLE >> 64 {
                    if overlaps(self.obstacle_aabbs[index], swept) {
                        c.obstacles.push(index);
                    }
                } else if data >> 64 == KIND_CAR >> 64 && index != i {
                    c.cars.push(index);
                }
            };
            if self.queries_stale {
                for (_, c) in self.physics.colliders.iter() {
                    if overlaps_aabb(c.compute_aabb(), swept) {
                        add(&mut out[i], c.user_data);
                    }
                }
            } else {
                for (_, c) in query.intersect_aabb_conservative(swept) {
                    add(&mut out[i], c.user_data);
                }
            }
            out[i].obstacles.sort_unstable();
            out[i].cars.sort_unstable();
        }
        // Car contact is symmetric: a sleeping car that a moving car may hit
        // must take part too.
        for i in 0..out.len() {
            for k in 0..out[i].cars.len() {
                let j = out[i].cars[k];
                if !out[j].cars.contains(&i) {
                    out[j].cars.push(i);
                    out[j].cars.sort_unstable();
                }
            }
        }
        out
    }

    /// Phase 4: groups of cars to deform together (ascending), from the
    /// cars that are awake or have candidates.
    fn islands(&self, candidates: &[Candidates]) -> Vec<Vec<usize>> {
        let n = self.cars.len();
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(parent: &mut [usize], mut i: usize) -> usize {
            while parent[i] != i {
                parent[i] = parent[parent[i]];
                i = parent[i];
            }
            i
        }
        for (i, c) in candidates.iter().enumerate() {
            for &j in &c.cars {
                let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
        let mut groups: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (i, (car, c)) in self.cars.iter().zip(candidates).enumerate() {
            let wanted = !car.asleep || !c.obstacles.is_empty() || !c.cars.is_empty();
            if wanted {
                let root = find(&mut parent, i);
                groups[root].push(i);
            }
        }
        groups.into_iter().filter(|g| !g.is_empty()).collect()
    }

    /// Phase 5: every island's substeps, on up to [`World::threads`]
    /// scoped threads (islands share no car, and each reads only its own
    /// cars, the static colliders and the candidates, so the result does not
    /// depend on which thread solves which island), then, in island order,
    /// the coupled motions handed back to rapier.
    fn solve_islands(
        &mut self,
        islands: &[Vec<usize>],
        candidates: &[Candidates],
        stats: &mut TickStats,
    ) {
        let ctx = IslandCtx {
            sim: self.params.sim,
            colliders: &self.physics.colliders,
            obstacle_colliders: &self.obstacle_colliders,
            obstacle_aabbs: &self.obstacle_aabbs,
            candidates,
        };
        let bodies = &self.physics.bodies;
        let mut slots: Vec<Option<&mut Car>> = self.cars.iter_mut().map(Some).collect();
        let jobs: Vec<Job<'_>> = islands
            .iter()
            .map(|island| {
                let cars: Vec<&mut Car> = island.iter().filter_map(|&i| slots[i].take()).collect();
                let motions = cars
                    .iter()
                    .map(|car| {
                        let rb = &bodies[car.body];
                        Motion {
                            pos: rb.translation(),
                            rot: *rb.rotation(),
                            lin: rb.linvel(),
                            ang: rb.angvel(),
                            inv_mass: 1.0 / car.model.mass_kg,
                            inv_inertia: car.model.principal_inertia().recip(),
                        }
                    })
                    .collect();
                Job {
                    island,
                    cars,
                    motions,
                }
            })
            .collect();
        let threads = self.threads.clamp(1, jobs.len().max(1));
        let outs: Vec<Solved<'_>> = if threads == 1 {
            jobs.into_iter().map(|j| ctx.solve(j)).collect()
        } else {
            // Greedy bins by cost (cars in the island), largest first; each
            // result goes back to its island's slot.
            let mut order: Vec<usize> = (0..jobs.len()).collect();
            order.sort_by_key(|&k| std::cmp::Reverse(jobs[k].cars.len()));
            let mut bin_of = vec![0usize; jobs.len()];
            let mut load = vec![0usize; threads];
            for &k in &order {
                let b = (0..threads).min_by_key(|&b| (load[b], b)).unwrap_or(0);
                load[b] += jobs[k].cars.len();
                bin_of[k] = b;
            }
            let mut bins: Vec<Vec<(usize, Job<'_>)>> = (0..threads).map(|_| Vec::new()).collect();
            for (k, job) in jobs.into_iter().enumerate() {
                bins[bin_of[k]].push((k, job));
            }
            let ctx = &ctx;
            let mut done: Vec<(usize, Solved<'_>)> = std::thread::scope(|scope| {
                // The first bin on the calling thread, the others spawned.
                let mut bins = bins.into_iter();
                let first = bins.next().unwrap_or_default();
                let handles: Vec<_> = bins
                    .map(|bin| scope.spawn(move || ctx.solve_bin(bin)))
                    .collect();
                let mut all = ctx.solve_bin(first);
                for h in handles {
                    match h.join() {
                        Ok(v) => all.extend(v),
                        Err(p) => std::panic::resume_unwind(p),
                    }
                }
                all
            });
            done.sort_by_key(|d| d.0);
            done.into_iter().map(|d| d.1).collect()
        };
        for (island, (cars, out)) in islands.iter().zip(outs) {
            for (k, car) in cars.into_iter().enumerate() {
                car.contacts = out.touched[k];
                stats.contacts += out.touched[k];
                stats.substeps += out.substeps;
                stats.deforming_cars += 1;
                car.asleep = false;
                let (m, s) = (out.motions[k], out.start[k]);
                if out.touched[k] == 0 && m.lin == s.lin && m.ang == s.ang {
                    continue;
                }
                // Only contacts act within the substeps: the momentum they
                // changed is the impulse they gave.
                car.impulse = ContactImpulse {
                    linear_ns: m.momentum() - s.momentum(),
                    angular_nms: m.angular_momentum() - s.angular_momentum(),
                    points: out.touched[k] as f32 / out.substeps.max(1) as f32,
                };
                // Hand the coupled motion back to rapier: the pose where the
                // substeps left it (the wheels' ray casts start there) and
                // the velocities as they ended; phase 6 places the pose
                // again once the wheels have acted.
                let rb = &mut self.physics.bodies[car.body];
                rb.set_position(m.pose(), true);
                rb.set_linvel(m.lin, true);
                rb.set_angvel(m.ang, true);
                car.handed_back = Some(m.pose());
            }
            debug_assert!(!island.is_empty());
        }
    }
}

/// One island to solve: its cars (ascending index) and their motions.
struct Job<'a> {
    island: &'a [usize],
    cars: Vec<&'a mut Car>,
    motions: Vec<Motion>,
}

/// An island's cars handed back with what their substeps produced.
type Solved<'c> = (Vec<&'c mut Car>, IslandOut);

/// What an island's substeps produced, for the serial hand-back to rapier.
struct IslandOut {
    motions: Vec<Motion>,
    start: Vec<Motion>,
    touched: Vec<u32>,
    substeps: u32,
}

/// What every island reads and no island writes.
struct IslandCtx<'a> {
    sim: crate::solver::SimParams,
    colliders: &'a ColliderSet,
    obstacle_colliders: &'a [ColliderHandle],
    obstacle_aabbs: &'a [(Vec3, Vec3)],
    candidates: &'a [Candidates],
}

impl IslandCtx<'_> {
    /// [`IslandCtx::solve`] for each island of a bin, keeping its index.
    fn solve_bin<'c>(&self, bin: Vec<(usize, Job<'c>)>) -> Vec<(usize, Solved<'c>)> {
        bin.into_iter()
            .map(|(k, job)| (k, self.solve(job)))
            .collect()
    }

    /// The substeps of one island: predict, solve, contacts, finish and
    /// bottoming per car, coupled to the cars' motions.
    fn solve<'c>(&self, job: Job<'c>) -> Solved<'c> {
        let Job {
            island,
            mut cars,
            mut motions,
        } = job;
        let (sim, candidates) = (self.sim, self.candidates);
        let dt = sim.dt;
        let radius = cars
            .iter()
            .map(|c| c.model.half_extents().length())
            .fold(0.0f32, f32::max);
        let fastest = motions
            .iter()
            .map(|m| m.max_point_speed(radius))
            .fold(0.0f32, f32::max);
        let travel = (fastest * dt / sim.max_substep_travel_m).ceil() as u32;
        let stable = cars
            .iter()
            .map(|c| c.deform.stable_substep_s(&sim))
            .fold(f32::INFINITY, f32::min);
        let stiff = (dt / stable).ceil().min(sim.max_substeps as f32) as u32;
        let substeps = travel.max(stiff).clamp(sim.substeps, sim.max_substeps);
        let h = dt / substeps as f32;
        let start: Vec<Motion> = motions.clone();
        let mut touched = vec![0u32; island.len()];
        let ground = HalfSpace::new(Vec3::Y);
        let ground_target = || Target {
            shape: &ground,
            pose: Pose::IDENTITY,
            prev_pose: Pose::IDENTITY,
            min: Vec3::new(f32::MIN, f32::MIN, f32::MIN),
            max: Vec3::new(f32::MAX, 0.0, f32::MAX),
            car: None,
            ground: true,
        };
        let static_targets: Vec<Vec<Target<'_>>> = island
            .iter()
            .map(|&i| {
                let ground = candidates[i].ground.then(ground_target);
                candidates[i]
                    .obstacles
                    .iter()
                    .map(|&o| {
                        let col = &self.colliders[self.obstacle_colliders[o]];
                        let (min, max) = self.obstacle_aabbs[o];
                        Target {
                            shape: col.shape(),
                            pose: *col.position(),
                            prev_pose: *col.position(),
                            min,
                            max,
                            car: None,
                            ground: false,
                        }
                    })
                    .chain(ground)
                    .collect()
            })
            .collect();
        // Each car's island-mates it may touch, by position in the island.
        let mates: Vec<Vec<usize>> = island
            .iter()
            .map(|&i| {
                candidates[i]
                    .cars
                    .iter()
                    .filter_map(|&j| island.iter().position(|&x| x == j))
                    .collect()
            })
            .collect();
        // Each pair of touching cars once, in island order.
        let mut pairs: Vec<(usize, usize)> = (mates.iter().enumerate())
            .flat_map(|(k, m)| m.iter().map(move |&j| (k.min(j), k.max(j))))
            .filter(|(a, b)| a != b)
            .collect();
        pairs.sort_unstable();
        pairs.dedup();
        let statics: Vec<Vec<&Target<'_>>> = (static_targets.iter())
            .map(|t| t.iter().collect())
            .collect();
        let mut starts = motions.clone();
        let mut scratch = contact::ContactScratch::default();
        let mut pair_scratch = car_contact::PairScratch::default();
        for substep in 0..substeps {
            starts.copy_from_slice(&motions);
            for (k, car) in cars.iter_mut().enumerate() {
                motions[k].advance(h);
                car.deform.predict(h);
                car.deform.solve(h, &sim);
            }
            for &(ka, kb) in &pairs {
                let (ca, cb) = two(&mut cars, ka, kb);
                let (ma, mb) = two(&mut motions, ka, kb);
                let got = car_contact::resolve_pair(
                    pair_car(ca, starts[ka], ma),
                    pair_car(cb, starts[kb], mb),
                    h,
                    substep % 2 == 1,
                    &mut pair_scratch,
                );
                touched[ka] += got[0];
                touched[kb] += got[1];
            }
            for k in 0..cars.len() {
                let car = &mut *cars[k];
                touched[k] += contact::project_points(
                    &mut car.deform,
                    &car.model.contact_samples,
                    &starts[k],
                    &mut motions[k],
                    &statics[k],
                    h,
                    &mut scratch,
                );
                if !car.deform.finish(h, &sim) {
                    continue;
                }
                // Crushed solid somewhere: the body itself stops at what it
                // meets, the other cars as rigid shapes where their points
                // are now.
                let live: Vec<(usize, SharedShape)> = (mates[k].iter())
                    .filter_map(|&kj| {
                        let c = &cars[kj];
                        car_contact::live_shape(&c.deform, &c.model.control.triangles)
                            .map(|s| (kj, s))
                    })
                    .collect();
                let cars_as_targets: Vec<Target<'_>> = (live.iter())
                    .map(|(kj, shape)| {
                        let pose = motions[*kj].pose();
                        let aabb = shape.compute_aabb(&pose);
                        Target {
                            shape: shape.as_ref(),
                            pose,
                            prev_pose: starts[*kj].pose(),
                            min: aabb.mins,
                            max: aabb.maxs,
                            car: Some((*kj, motions[*kj])),
                            ground: false,
                        }
                    })
                    .collect();
                let all: Vec<&Target<'_>> = (static_targets[k].iter())
                    .chain(cars_as_targets.iter())
                    .collect();
                contact::resolve_bottoming(
                    &cars[k].deform,
                    &mut motions[k],
                    &all,
                    &mut scratch.reactions,
                );
                for r in scratch.reactions.drain(..) {
                    motions[r.car].apply_impulse(r.impulse, r.at);
                }
            }
        }
        (
            cars,
            IslandOut {
                motions,
                start,
                touched,
                substeps,
            },
        )
    }
}

/// Two distinct elements of a slice, `i < j`, both mutable.
fn two<T>(v: &mut [T], i: usize, j: usize) -> (&mut T, &mut T) {
    debug_assert!(i < j);
    let (lo, hi) = v.split_at_mut(j);
    (&mut lo[i], &mut hi[0])
}

/// A car of an island as one side of a car-car contact.
fn pair_car<'a>(
    car: &'a mut Car,
    start: Motion,
    motion: &'a mut Motion,
) -> car_contact::PairCar<'a> {
    let Car { deform, model, .. } = car;
    car_contact::PairCar {
        deform,
        samples: &model.contact_samples,
        triangles: &model.control.triangles,
        start,
        motion,
    }
}

fn overlaps((min, max): (Vec3, Vec3), b: Aabb) -> bool {
    min.cmple(b.maxs).all() && max.cmpge(b.mins).all()
}

fn overlaps_aabb(a: Aabb, b: Aabb) -> bool {
    overlaps((a.mins, a.maxs), b)
}
