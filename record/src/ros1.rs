//! The few ROS 1 messages the log writes in ROS 1 encoding, serialised by
//! hand (little-endian, length-prefixed strings), with their full
//! definitions as MCAP `ros1msg` schemas so any ROS 1 tool can decode them.

pub const SEP: &str =
    "================================================================================\n";

pub fn pose_stamped_schema() -> String {
    format!(
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n{SEP}MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n{SEP}MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n{SEP}MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n{SEP}MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
    )
}

pub const FLOAT64_SCHEMA: &str = "float64 data\n";

pub fn path_schema() -> String {
    format!(
        "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n{SEP}MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n{SEP}MSG: geometry_msgs/PoseStamped\nstd_msgs/Header header\ngeometry_msgs/Pose pose\n{SEP}MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n{SEP}MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n{SEP}MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
    )
}

fn header(out: &mut Vec<u8>, seq: u32, t_ns: u64, frame: &str) {
    out.extend_from_slice(&seq.to_le_bytes());
    let secs = u32::try_from(t_ns / 1_000_000_000).unwrap_or(u32::MAX);
    let nsecs = u32::try_from(t_ns % 1_000_000_000).unwrap_or(0);
    out.extend_from_slice(&secs.to_le_bytes());
    out.extend_from_slice(&nsecs.to_le_bytes());
    let len = u32::try_from(frame.len()).unwrap_or(0);
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(frame.as_bytes());
}

/// geometry_msgs/PoseStamped at `p` with heading `yaw_rad` (ENU).
pub fn pose_stamped(seq: u32, t_ns: u64, frame: &str, p: [f64; 3], yaw_rad: f64) -> Vec<u8> {
    let mut out = Vec::with_capacity(96);
    header(&mut out, seq, t_ns, frame);
    let (s, c) = (0.5 * yaw_rad).sin_cos();
    for v in [p[0], p[1], p[2], 0.0, 0.0, s, c] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// nav_msgs/Path: one pose per (time, position, heading) waypoint, each
/// stamped at its own time.
pub fn path(
    seq: u32,
    t_ns: u64,
    frame: &str,
    poses: impl ExactSizeIterator<Item = (u64, [f64; 3], f64)>,
) -> Vec<u8> {
    let mut out = Vec::with_capacity(32 + poses.len() * 80);
    header(&mut out, seq, t_ns, frame);
    let n = u32::try_from(poses.len()).unwrap_or(u32::MAX);
    out.extend_from_slice(&n.to_le_bytes());
    for (t, p, yaw) in poses.take(n as usize) {
        out.extend_from_slice(&pose_stamped(0, t, frame, p, yaw));
    }
    out
}

pub fn float64(v: f64) -> Vec<u8> {
    v.to_le_bytes().to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_stamped_layout() {
        let b = pose_stamped(7, 1_500_000_000, "map", [1.0, 2.0, 3.0], 0.0);
        assert_eq!(&b[0..4], &7u32.to_le_bytes());
        assert_eq!(&b[4..8], &1u32.to_le_bytes());
        assert_eq!(&b[8..12], &500_000_000u32.to_le_bytes());
        assert_eq!(&b[12..16], &3u32.to_le_bytes());
        assert_eq!(&b[16..19], b"map");
        assert_eq!(b.len(), 19 + 7 * 8);
        assert_eq!(f64::from_le_bytes(b[19..27].try_into().expect("8")), 1.0);
        // w of the identity quaternion is last.
        assert_eq!(f64::from_le_bytes(b[67..75].try_into().expect("8")), 1.0);
    }

    #[test]
    fn path_layout() {
        let poses = [
            (2_000_000_000, [1.0, 2.0, 0.0], 0.0),
            (2_100_000_000, [1.5, 2.0, 0.0], 0.1),
        ];
        let b = path(3, 1_500_000_000, "map", poses.into_iter());
        assert_eq!(&b[0..4], &3u32.to_le_bytes());
        // After the 19-byte header, the array's length, then PoseStamped's.
        assert_eq!(&b[19..23], &2u32.to_le_bytes());
        let one = pose_stamped(0, 2_000_000_000, "map", [1.0, 2.0, 0.0], 0.0);
        assert_eq!(&b[23..23 + one.len()], &one[..]);
        assert_eq!(b.len(), 23 + 2 * one.len());
    }
}
