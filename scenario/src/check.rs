//! The scenario's checks: every value the system cannot run is refused, naming the field and the
//! value; and the edges derived from a `shape`.

use crate::error::ScenarioError;
use crate::limits;
use crate::program::agent_program_problem;
use crate::spec::{EdgeDef, Scenario};
use math::kinematics::control_point;
use messages::{MAX_EDGES, MAX_ROBOTS};

/// The restart back-off, from the scenario or `--restart-backoff` (`field` names which): a time of
/// at most [`limits::MAX_BACKOFF_S`].
pub fn check_backoff(field: &str, value: f64) -> Result<(), ScenarioError> {
    crate::seconds::seconds(field, value)?;
    if value > limits::MAX_BACKOFF_S {
        return Err(limits::out_of_range(field, value, format!("[0, {}] s", limits::MAX_BACKOFF_S)));
    }
    Ok(())
}

/// The restart policy's numbers, from the scenario or from the run's host (a joining bridge's
/// agents restart by them): at most [`limits::MAX_RESTARTS`] restarts, the back-off as
/// [`check_backoff`] takes it.
pub fn check_restarts(max_restarts: u32, backoff_s: f64) -> Result<(), ScenarioError> {
    limits::count_at_most("max_restarts", max_restarts, limits::MAX_RESTARTS)?;
    check_backoff("restart_backoff_s", backoff_s)
}

/// The hang timeout, from the scenario or `--hang-timeout` (`field` names which): a time of at
/// least two ticks of `rate_hz`.
pub fn check_hang_timeout(field: &str, value: f64, rate_hz: f64) -> Result<(), ScenarioError> {
    crate::seconds::positive_seconds(field, value)?;
    let min = limits::MIN_HANG_TIMEOUT_TICKS / rate_hz;
    if value < min {
        return Err(ScenarioError::HangTimeoutTooShort { field: field.into(), value, min });
    }
    Ok(())
}

/// Control points closer than this count as coinciding, m.
pub const COINCIDENT_TOLERANCE_M: f64 = 1e-6;
/// |det[p12, p23]| / (‖p12‖ ‖p23‖) below this counts as collinear (the sine of the angle).
pub const COLLINEAR_TOLERANCE: f64 = 1e-9;

impl Scenario {
    /// Derives `edges` from `shape` when the scenario gives a shape (once; a resolved scenario,
    /// such as a recording's, is left as it is).
    pub fn resolve(&mut self) -> Result<(), ScenarioError> {
        let Some(shape) = &self.shape else { return Ok(()) };
        if self.derived_edges {
            return Ok(());
        }
        if !self.edges.is_empty() {
            return Err(ScenarioError::ShapeAndEdges);
        }
        if shape.len() != self.robots.len() {
            return Err(ScenarioError::ShapeLength { points: shape.len(), robots: self.robots.len() });
        }
        for (k, p) in shape.iter().enumerate() {
            limits::within(&format!("shape[{k}][0]"), p[0], limits::MAX_LENGTH_M)?;
            limits::within(&format!("shape[{k}][1]"), p[1], limits::MAX_LENGTH_M)?;
        }
        let pts = self.shape_points().unwrap_or_default();
        for a in 0..pts.len() {
            for b in a + 1..pts.len() {
                if (pts[a] - pts[b]).norm() < COINCIDENT_TOLERANCE_M {
                    return Err(ScenarioError::ShapeCoinciding { a, b });
                }
            }
        }
        let edges = math::rigidity::shape_edges(&pts).map_err(|index| ScenarioError::ShapeCollinear { index })?;
        self.edges =
            edges.iter().map(|e| EdgeDef { between: [e.i as u32 + 1, e.j as u32 + 1], distance: e.d }).collect();
        self.derived_edges = true;
        Ok(())
    }

    /// Checks every value; the first problem found is returned. What a run configuration carries
    /// is checked first ([`Scenario::validate_run`]), then what only the launcher uses.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        use limits::*;
        self.validate_run()?;
        positive("duration_s", self.duration_s)?;
        crate::seconds::seconds("duration_s", self.duration_s)?;
        if self.duration_s * self.rate_hz < 1.0 {
            return Err(ScenarioError::TooFewTicks {
                field: "duration_s × rate_hz".into(),
                value: self.duration_s * self.rate_hz,
            });
        }
        positive_at_most("settle_tolerance", self.settle_tolerance, MAX_LENGTH_M)?;
        check_restarts(self.max_restarts, self.restart_backoff_s)?;
        check_hang_timeout("hang_timeout_s", self.hang_timeout_s, self.rate_hz)?;
        self.plant.validate_program()?;
        for (index, r) in self.robots.iter().enumerate() {
            if let Some(argv) = &r.agent
                && let Some(why) = agent_program_problem(argv)
            {
                return Err(ScenarioError::BadAgent { index, argv: argv.clone(), why });
            }
        }
        Ok(())
    }

    /// Checks what the run's configuration carries ([`Scenario::run_config`]): the rate, the law,
    /// the robot, `[plant]` but its program, `[sensing]`, the robots' poses and the formation
    /// graph. The launcher's check ([`Scenario::validate`]) begins with it, and a run
    /// configuration from another host passes it too ([`crate::check_run_config`]).
    pub fn validate_run(&self) -> Result<(), ScenarioError> {
        use limits::*;
        positive_at_most("rate_hz", self.rate_hz, MAX_RATE_HZ)?;
        positive_at_most("gain", self.gain, MAX_GAIN)?;
        within("velocity[0]", self.velocity[0], MAX_SPEED_MPS)?;
        within("velocity[1]", self.velocity[1], MAX_SPEED_MPS)?;
        count_at_most("hold_ticks", self.hold_ticks, MAX_HOLD_TICKS)?;
        limits::in_range("robot.axle_track", self.robot.axle_track, limits::MIN_ROBOT_SIZE_M, MAX_ROBOT_SIZE_M)?;
        if let Some(c) = self.robot.lookahead {
            positive_at_most("robot.lookahead", c, MAX_ROBOT_SIZE_M)?;
        }
        positive_at_most("robot.max_wheel_speed", self.robot.max_wheel_speed, MAX_SPEED_MPS)?;
        self.plant.validate(self.dt_s(), self.robot.axle_track)?;
        self.sensing.validate()?;

        let n = self.robots.len();
        if n < 2 {
            return Err(ScenarioError::TooFewRobots { count: n });
        }
        if n > MAX_ROBOTS {
            return Err(ScenarioError::TooManyRobots { count: n, max: MAX_ROBOTS });
        }
        for (index, r) in self.robots.iter().enumerate() {
            for (k, v) in r.pose.iter().enumerate() {
                let max = if k == 2 { MAX_HEADING_RAD } else { MAX_LENGTH_M };
                within(&format!("robots[{index}].pose[{k}]"), *v, max)?;
            }
        }
        self.validate_edges()?;
        self.validate_initial_points()?;

        let norm = (self.velocity[0].powi(2) + self.velocity[1].powi(2)).sqrt();
        if norm >= self.robot.max_wheel_speed {
            return Err(ScenarioError::VelocityTooFast {
                vx: self.velocity[0],
                vy: self.velocity[1],
                norm,
                max: self.robot.max_wheel_speed,
            });
        }
        Ok(())
    }

    fn validate_edges(&self) -> Result<(), ScenarioError> {
        let n = self.robots.len();
        if self.edges.is_empty() {
            return Err(ScenarioError::NoEdges);
        }
        if self.edges.len() > MAX_EDGES {
            return Err(ScenarioError::TooManyEdges { count: self.edges.len(), max: MAX_EDGES });
        }
        for (index, e) in self.edges.iter().enumerate() {
            let [a, b] = e.between;
            for id in [a, b] {
                if id == 0 || id as usize > n {
                    return Err(ScenarioError::UnknownRobot { index, a, b, id, count: n });
                }
            }
            if a == b {
                return Err(ScenarioError::SelfEdge { index, id: a });
            }
            if let Some(first) = self.edges[..index].iter().position(|f| same_pair(f.between, e.between)) {
                return Err(ScenarioError::DuplicateEdge { index, a, b, first });
            }
            limits::positive_at_most(&format!("edges[{index}].distance"), e.distance, limits::MAX_LENGTH_M)?;
        }
        // Connected: a flood fill from robot 1.
        let mut reached = vec![false; n];
        reached[0] = true;
        let mut changed = true;
        while changed {
            changed = false;
            for e in &self.edges {
                let (a, b) = (e.between[0] as usize - 1, e.between[1] as usize - 1);
                if reached[a] != reached[b] {
                    reached[a] = true;
                    reached[b] = true;
                    changed = true;
                }
            }
        }
        if let Some(missing) = reached.iter().position(|r| !r) {
            return Err(ScenarioError::Disconnected { id: missing as u32 + 1 });
        }
        if n > 3 {
            // Rigid (Laman's count, then the rigidity matrix's rank) and realizable (placing the
            // robots one by one along a Henneberg order).
            let edges: Vec<_> = self
                .edges
                .iter()
                .map(|e| math::rigidity::Edge {
                    i: e.between[0] as usize - 1,
                    j: e.between[1] as usize - 1,
                    d: e.distance,
                })
                .collect();
            math::rigidity::check_rigid(n, &edges)?;
            math::rigidity::realize(n, &edges)?;
        }
        if n == 3 {
            let d = |a: u32, b: u32| {
                self.edges
                    .iter()
                    .find(|e| same_pair(e.between, [a, b]))
                    .map(|e| e.distance)
                    .ok_or(ScenarioError::MissingTriangleEdge { a, b })
            };
            let (d12, d23, d13) = (d(1, 2)?, d(2, 3)?, d(1, 3)?);
            for (i, j, k, dij, dik, djk) in
                [(1, 2, 3, d12, d13, d23), (2, 3, 1, d23, d12, d13), (1, 3, 2, d13, d12, d23)]
            {
                if dij >= dik + djk {
                    return Err(ScenarioError::NotRealizable { i, j, k, d_ij: dij, sum: dik + djk });
                }
            }
        }
        Ok(())
    }

    fn validate_initial_points(&self) -> Result<(), ScenarioError> {
        let c = self.robot.lookahead_m();
        let points: Vec<_> = (0..self.robots.len()).map(|i| control_point(&self.initial_pose(i), c)).collect();
        for a in 0..points.len() {
            for b in a + 1..points.len() {
                if (points[a] - points[b]).norm() < COINCIDENT_TOLERANCE_M {
                    return Err(ScenarioError::Coinciding {
                        a: a as u32 + 1,
                        b: b as u32 + 1,
                        a_index: a,
                        b_index: b,
                        x: points[a].x,
                        y: points[a].y,
                    });
                }
            }
        }
        if points.len() == 3 {
            let p12 = points[0] - points[1];
            let p23 = points[1] - points[2];
            let det = p12.x * p23.y - p12.y * p23.x;
            if det.abs() <= COLLINEAR_TOLERANCE * p12.norm() * p23.norm() {
                return Err(ScenarioError::Collinear { det });
            }
        }
        Ok(())
    }
}

fn same_pair(a: [u32; 2], b: [u32; 2]) -> bool {
    (a[0] == b[0] && a[1] == b[1]) || (a[0] == b[1] && a[1] == b[0])
}
