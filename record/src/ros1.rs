//! The ROS 1 messages the log writes, serialised by hand (little-endian,
//! length-prefixed strings and arrays), with their full definitions as
//! MCAP `ros1msg` schemas so any ROS 1 tool can decode them.

pub const SEP: &str =
    "================================================================================\n";

const HEADER_DEF: &str = "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n";
const POSE_DEF: &str = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n";
const POINT_DEF: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION_DEF: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";
const VECTOR3_DEF: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

/// A message's own fields, then each type it uses (gendeps' layout).
fn definition(fields: &str, deps: &[&str]) -> String {
    let mut s = fields.to_owned();
    for d in deps {
        s.push_str(SEP);
        s.push_str(d);
    }
    s
}

pub fn pose_stamped_schema() -> String {
    definition(
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
        &[HEADER_DEF, POSE_DEF, POINT_DEF, QUATERNION_DEF],
    )
}

pub const FLOAT64_SCHEMA: &str = "float64 data\n";
pub const STRING_SCHEMA: &str = "string data\n";

pub fn path_schema() -> String {
    let pose_stamped =
        "MSG: geometry_msgs/PoseStamped\nstd_msgs/Header header\ngeometry_msgs/Pose pose\n";
    definition(
        "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
        &[
            HEADER_DEF,
            pose_stamped,
            POSE_DEF,
            POINT_DEF,
            QUATERNION_DEF,
        ],
    )
}

pub fn nav_sat_fix_schema() -> String {
    definition(
        "std_msgs/Header header\nsensor_msgs/NavSatStatus status\nfloat64 latitude\nfloat64 longitude\nfloat64 altitude\nfloat64[9] position_covariance\nuint8 position_covariance_type\n",
        &[HEADER_DEF, "MSG: sensor_msgs/NavSatStatus\nint8 status\nuint16 service\n"],
    )
}

pub fn imu_schema() -> String {
    definition(
        "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
        &[HEADER_DEF, QUATERNION_DEF, VECTOR3_DEF],
    )
}

pub fn pose_with_covariance_stamped_schema() -> String {
    definition(
        "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n",
        &[
            HEADER_DEF,
            "MSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance\n",
            POSE_DEF,
            POINT_DEF,
            QUATERNION_DEF,
        ],
    )
}

pub fn joint_state_schema() -> String {
    definition(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
        &[HEADER_DEF],
    )
}

fn len_u32(n: usize) -> [u8; 4] {
    u32::try_from(n).unwrap_or(u32::MAX).to_le_bytes()
}

fn string(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&len_u32(s.len()));
    out.extend_from_slice(s.as_bytes());
}

fn floats(out: &mut Vec<u8>, v: &[f64]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn header(out: &mut Vec<u8>, seq: u32, t_ns: u64, frame: &str) {
    out.extend_from_slice(&seq.to_le_bytes());
    let secs = u32::try_from(t_ns / 1_000_000_000).unwrap_or(u32::MAX);
    let nsecs = u32::try_from(t_ns % 1_000_000_000).unwrap_or(0);
    out.extend_from_slice(&secs.to_le_bytes());
    out.extend_from_slice(&nsecs.to_le_bytes());
    string(out, frame);
}

/// The quaternion of a heading about up (ENU), as x, y, z, w.
fn yaw_quaternion(yaw_rad: f64) -> [f64; 4] {
    let (s, c) = (0.5 * yaw_rad).sin_cos();
    [0.0, 0.0, s, c]
}

/// geometry_msgs/PoseStamped at `p` with heading `yaw_rad` (ENU).
pub fn pose_stamped(seq: u32, t_ns: u64, frame: &str, p: [f64; 3], yaw_rad: f64) -> Vec<u8> {
    let mut out = Vec::with_capacity(96);
    header(&mut out, seq, t_ns, frame);
    floats(&mut out, &p);
    floats(&mut out, &yaw_quaternion(yaw_rad));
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
    let n = poses.len();
    out.extend_from_slice(&len_u32(n));
    for (t, p, yaw) in poses.take(n) {
        out.extend_from_slice(&pose_stamped(0, t, frame, p, yaw));
    }
    out
}

pub fn float64(v: f64) -> Vec<u8> {
    v.to_le_bytes().to_vec()
}

pub fn string_msg(s: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(4 + s.len());
    string(&mut out, s);
    out
}

/// sensor_msgs/NavSatFix (covariance type 3, known, when it is not all zero).
pub fn nav_sat_fix(seq: u32, frame: &str, f: &hal::GnssFix) -> Vec<u8> {
    let mut out = Vec::with_capacity(128);
    header(&mut out, seq, f.stamp.as_nanos(), frame);
    out.extend_from_slice(&f.status.nav_sat_status().to_le_bytes());
    out.extend_from_slice(&1u16.to_le_bytes());
    let p = &f.position;
    floats(&mut out, &[p.latitude_deg, p.longitude_deg, p.altitude_m]);
    floats(&mut out, &f.covariance_enu_m2);
    let known = f.covariance_enu_m2.iter().any(|v| *v != 0.0);
    out.push(if known { 3 } else { 0 });
    out
}

/// sensor_msgs/Imu.
pub fn imu(seq: u32, frame: &str, s: &hal::ImuSample) -> Vec<u8> {
    let mut out = Vec::with_capacity(320);
    header(&mut out, seq, s.stamp.as_nanos(), frame);
    let q = s.orientation;
    floats(&mut out, &[q.x, q.y, q.z, q.w]);
    floats(&mut out, &s.orientation_covariance);
    floats(&mut out, &s.angular_velocity_rad_s);
    floats(&mut out, &s.angular_velocity_covariance);
    floats(&mut out, &s.linear_acceleration_m_s2);
    floats(&mut out, &s.linear_acceleration_covariance);
    out
}

/// geometry_msgs/PoseWithCovarianceStamped of a position (no heading:
/// the identity orientation, its covariance rows zero).
pub fn position_with_covariance(
    seq: u32,
    t_ns: u64,
    frame: &str,
    p: [f64; 3],
    covariance_m2: &[f64; 9],
) -> Vec<u8> {
    let mut out = Vec::with_capacity(400);
    header(&mut out, seq, t_ns, frame);
    floats(&mut out, &p);
    floats(&mut out, &yaw_quaternion(0.0));
    let mut cov = [0.0; 36];
    for r in 0..3 {
        cov[r * 6..r * 6 + 3].copy_from_slice(&covariance_m2[r * 3..r * 3 + 3]);
    }
    floats(&mut out, &cov);
    out
}

/// sensor_msgs/JointState of named joints' positions and efforts (no velocities).
pub fn joint_state(seq: u32, t_ns: u64, joints: &[(&str, f64, f64)]) -> Vec<u8> {
    let mut out = Vec::with_capacity(64 + joints.len() * 40);
    header(&mut out, seq, t_ns, "");
    out.extend_from_slice(&len_u32(joints.len()));
    for (name, _, _) in joints {
        string(&mut out, name);
    }
    out.extend_from_slice(&len_u32(joints.len()));
    for (_, position, _) in joints {
        floats(&mut out, &[*position]);
    }
    out.extend_from_slice(&len_u32(0));
    out.extend_from_slice(&len_u32(joints.len()));
    for (_, _, effort) in joints {
        floats(&mut out, &[*effort]);
    }
    out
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
