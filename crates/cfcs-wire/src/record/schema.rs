//! The `ros2msg` schemas of the recorded types: each type's .msg definition (the standard ones
//! as field lists of their Jazzy interfaces, in the order `crate::msg` serialises them; ours the
//! files of `msgs/cfcs_msgs`), and the schema text MCAP readers expect, the top type followed by
//! every type it depends on, each after a line of 80 `=` and `MSG: package/Name`.

/// The .msg definition of `package/Name`, if it is one the nodes publish or depend on.
pub fn definition(name: &str) -> Option<&'static str> {
    Some(match name {
        "builtin_interfaces/Time" => "int32 sec\nuint32 nanosec\n",
        "std_msgs/Header" => "builtin_interfaces/Time stamp\nstring frame_id\n",
        "sensor_msgs/Range" => {
            "uint8 ULTRASOUND=0\nuint8 INFRARED=1\nstd_msgs/Header header\nuint8 radiation_type\n\
             float32 field_of_view\nfloat32 min_range\nfloat32 max_range\nfloat32 range\n\
             float32 variance\n"
        }
        "sensor_msgs/Image" => {
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n\
             uint8 is_bigendian\nuint32 step\nuint8[] data\n"
        }
        "geometry_msgs/Vector3" => "float64 x\nfloat64 y\nfloat64 z\n",
        "geometry_msgs/Twist" => "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
        "geometry_msgs/TwistStamped" => "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
        "geometry_msgs/Point" => "float64 x\nfloat64 y\nfloat64 z\n",
        "geometry_msgs/Quaternion" => "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
        "geometry_msgs/Pose" => {
            "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
        }
        "geometry_msgs/PoseWithCovariance" => "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
        "geometry_msgs/TwistWithCovariance" => {
            "geometry_msgs/Twist twist\nfloat64[36] covariance\n"
        }
        "nav_msgs/Odometry" => {
            "std_msgs/Header header\nstring child_frame_id\n\
             geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
        }
        "rosgraph_msgs/Clock" => "builtin_interfaces/Time clock\n",
        "std_msgs/Float64" => "float64 data\n",
        "cfcs_msgs/EpisodeStatus" => {
            include_str!("../../../../msgs/cfcs_msgs/msg/EpisodeStatus.msg")
        }
        "cfcs_msgs/Rule" => include_str!("../../../../msgs/cfcs_msgs/msg/Rule.msg"),
        "cfcs_msgs/RuleBase" => include_str!("../../../../msgs/cfcs_msgs/msg/RuleBase.msg"),
        "cfcs_msgs/Sequence" => include_str!("../../../../msgs/cfcs_msgs/msg/Sequence.msg"),
        _ => return None,
    })
}

/// The types a definition of package `pkg` names, fully qualified, in order of appearance.
fn dependencies(pkg: &str, def: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in def.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let Some(ty) = line.split_whitespace().next() else {
            continue;
        };
        let base = ty.split('[').next().unwrap_or(ty);
        let primitive = matches!(
            base,
            "bool"
                | "byte"
                | "char"
                | "float32"
                | "float64"
                | "int8"
                | "uint8"
                | "int16"
                | "uint16"
                | "int32"
                | "uint32"
                | "int64"
                | "uint64"
                | "string"
                | "wstring"
        ) || base.starts_with("string<=");
        if primitive {
            continue;
        }
        let full = if base.contains('/') {
            base.replace("/msg/", "/")
        } else {
            format!("{pkg}/{base}")
        };
        if !out.contains(&full) {
            out.push(full);
        }
    }
    out
}

/// The `ros2msg` schema of `package/Name`: its definition, then each type it depends on
/// (depth first, each once). `None` if any definition is unknown.
pub fn schema_text(name: &str) -> Option<String> {
    let mut text = definition(name)?.to_string();
    let mut seen = vec![name.to_string()];
    let mut todo = deps_of(name)?;
    todo.reverse();
    while let Some(dep) = todo.pop() {
        if seen.contains(&dep) {
            continue;
        }
        let def = definition(&dep)?;
        if !text.ends_with('\n') {
            text.push('\n');
        }
        text.push_str(&"=".repeat(80));
        text.push_str(&format!("\nMSG: {dep}\n{def}"));
        let mut more = deps_of(&dep)?;
        more.reverse();
        todo.extend(more);
        seen.push(dep);
    }
    Some(text)
}

fn deps_of(name: &str) -> Option<Vec<String>> {
    let pkg = name.split('/').next()?;
    Some(dependencies(pkg, definition(name)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odometry_carries_every_dependent_definition_once() {
        let s = schema_text("nav_msgs/Odometry").unwrap();
        let msgs: Vec<&str> = s.lines().filter(|l| l.starts_with("MSG: ")).collect();
        assert_eq!(
            msgs,
            [
                "MSG: std_msgs/Header",
                "MSG: builtin_interfaces/Time",
                "MSG: geometry_msgs/PoseWithCovariance",
                "MSG: geometry_msgs/Pose",
                "MSG: geometry_msgs/Point",
                "MSG: geometry_msgs/Quaternion",
                "MSG: geometry_msgs/TwistWithCovariance",
                "MSG: geometry_msgs/Twist",
                "MSG: geometry_msgs/Vector3",
            ]
        );
        assert!(s.starts_with("std_msgs/Header header\n"));
    }

    #[test]
    fn our_rule_base_resolves_its_package_local_types() {
        let s = schema_text("cfcs_msgs/RuleBase").unwrap();
        for t in ["cfcs_msgs/Rule", "cfcs_msgs/Sequence", "std_msgs/Header"] {
            assert!(s.contains(&format!("MSG: {t}\n")), "{t} missing");
        }
        assert!(schema_text("sensor_msgs/Range")
            .unwrap()
            .contains("uint8 INFRARED=1"));
        assert!(schema_text("nope/Nothing").is_none());
    }
}
