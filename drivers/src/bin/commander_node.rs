//! The mission commander: `rosrun tether_team commander_node`.
fn main() -> std::process::ExitCode {
    match drivers::ros::commander_node::main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("commander_node: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
