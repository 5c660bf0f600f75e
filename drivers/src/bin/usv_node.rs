//! The vessel node: `rosrun tether_team usv_node`.
fn main() -> std::process::ExitCode {
    drivers::ros::node::exit_code("usv_node", drivers::ros::usv_node::main())
}
