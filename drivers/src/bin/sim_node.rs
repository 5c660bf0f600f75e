//! The simulated world on ROS: `rosrun tether_team sim_node`.
fn main() -> std::process::ExitCode {
    match drivers::ros::sim_node::main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sim_node: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
