//! The vessel node: `rosrun tether_team usv_node`.
fn main() -> std::process::ExitCode {
    match drivers::ros::usv_node::main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("usv_node: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
