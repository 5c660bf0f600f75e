// The ROS message definitions are read at compile time by rosrust's macro.
fn main() {
    println!("cargo:rerun-if-changed=msg");
}
