//! The simulated world on the vessel's topics (and its UAV over MAVLink):
//! `rosrun tether_team sim_node`.
fn main() -> std::process::ExitCode {
    drivers::ros::node::exit_code("sim_node", sim_link::node::main())
}
