//! `ros2-bridge`: a run seen from ROS 2, and robots driven by ROS 2 nodes.
//!
//! - `ros2-bridge --domain RUN [--ros-domain-id N] [--localhost]`: publishes the run's odometry,
//!   tf, clock and separation errors.
//! - `ros2-bridge --id N --domain RUN`: robot N's agent, answering each tick with the newest
//!   `/robotN/cmd_vel`; the launcher starts it so for `launch --agent N=ros2`.
//!
//! Exit codes: 0 the run ended (or SIGINT/SIGTERM); 1 a failure; 2 bad input.

use clap::Parser;
use ros2_bridge::Ros2Error;
use ros2_bridge::drive::DriveOptions;
use ros2_bridge::ros::RosDomain;
use std::process::ExitCode;
use std::time::Duration;

/// Shows a formation run to ROS 2 (DDS), or drives one robot from a ROS 2 node.
#[derive(Parser, Debug)]
#[command(name = "ros2-bridge", version, about)]
struct Args {
    #[command(flatten)]
    join: ipc::cli::JoinArgs,
    /// Drive robot ID from `/robotID/cmd_vel` (as its agent) instead of publishing the run.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=messages::MAX_ROBOTS as i64))]
    id: Option<u32>,
    /// The ROS 2 domain id, 0 to 232 (default: $ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    ros_domain_id: Option<u16>,
    /// Discover ROS 2 peers on this host only, over loopback (default: on when
    /// $ROS_AUTOMATIC_DISCOVERY_RANGE is LOCALHOST).
    #[arg(long)]
    localhost: bool,
    /// With --id: seconds a cmd_vel is held in realtime, and the longest wait for the answer
    /// of a tick in lockstep.
    #[arg(long, default_value_t = 2.0, requires = "id")]
    cmd_vel_timeout: f64,
    /// With --id: seconds to wait for the ROS 2 node before the robot's sensing is taken.
    #[arg(long, default_value_t = 60.0, requires = "id")]
    node_timeout: f64,
    /// With --id: the parameters the launcher passes (`launch --param N.cmd_vel=stamped`):
    /// `{"cmd_vel": "twist"}` (default) or `{"cmd_vel": "stamped"}` (geometry_msgs/TwistStamped).
    #[arg(long, value_name = "JSON", requires = "id")]
    params: Option<String>,
}

fn seconds(flag: &str, value: f64) -> Result<Duration, Ros2Error> {
    if value.is_finite() && value > 0.0 && value <= 3600.0 {
        Ok(Duration::from_secs_f64(value))
    } else {
        Err(Ros2Error::Usage(format!("`{flag} {value}`: must be more than 0 and at most 3600 s")))
    }
}

fn run(a: Args) -> Result<String, Ros2Error> {
    let (env_id, env_localhost) = RosDomain::from_env()?;
    let ros = RosDomain::new(a.ros_domain_id.unwrap_or(env_id), a.localhost || env_localhost)?;
    let Some(id) = a.id else {
        return ros2_bridge::watch(&a.join.domain, ros).map(|why| format!("the run ended ({why})"));
    };
    let params: ros2_bridge::drive::DriveParams = agents::parse_params(a.params.as_deref())
        .map_err(|e| Ros2Error::Usage(format!("{e} (the bridge takes `cmd_vel`: \"twist\" or \"stamped\")")))?;
    let opts = DriveOptions {
        id,
        domain: a.join.domain,
        ros,
        cmd_vel_timeout: seconds("--cmd-vel-timeout", a.cmd_vel_timeout)?,
        node_timeout: seconds("--node-timeout", a.node_timeout)?,
        cmd_vel: params.cmd_vel,
    };
    ros2_bridge::drive::run(&opts).map(|why| format!("robot {id}: the run ended ({why})"))
}

fn main() -> ExitCode {
    let args = Args::parse();
    ipc::catch_termination_and_hangup();
    ipc::cli::quiet_iceoryx2();
    match run(args) {
        Ok(msg) => {
            eprintln!("ros2-bridge: {msg}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("ros2-bridge: error: {e}");
            if e.is_usage() { ExitCode::from(2) } else { ExitCode::FAILURE }
        }
    }
}
