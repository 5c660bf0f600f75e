//! The mission commander: `rosrun tether_team commander_node`.
fn main() -> std::process::ExitCode {
    drivers::ros::node::exit_code("commander_node", drivers::ros::commander::main())
}
