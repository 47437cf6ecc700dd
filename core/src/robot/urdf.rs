//! URDF → [`RobotModel`]. The only file that sees urdf-rs types.
//!
//! The kinematic chain is the path from the root link to the tool link. The tool link is, in
//! order of preference: the one asked for, `tool_h`, `tool0`, or the deepest link reached
//! through revolute and fixed joints only. The path must hold exactly six revolute (or
//! continuous) joints and otherwise fixed ones. Links off the path (a gripper's fingers) may
//! hang on fixed joints and at most one prismatic joint each.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Unit, Vector3};

use super::chain::{Attachment, Chain, ChainJoint, FingerJoint, Geometry, RobotModel, Visual};
use crate::se3::{pose_from_xyz_rpy, Pose};
use crate::{Error, Result};

/// Link names recognised as the paper's tool frame {H} and as UR's flange.
pub const TOOL_LINK: &str = "tool_h";
pub const FLANGE_LINK: &str = "tool0";

impl RobotModel {
    /// Loads a URDF file.
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_urdf_str(&text, &path.display().to_string())
    }

    /// Loads a URDF from a string; `source_name` names it in errors (a file path, say).
    pub fn from_urdf_str(text: &str, source_name: &str) -> Result<Self> {
        Self::from_urdf_str_with_tool(text, source_name, None)
    }

    /// Like [`RobotModel::from_urdf_str`], with an explicit tool link.
    pub fn from_urdf_str_with_tool(
        text: &str,
        source_name: &str,
        tool_link: Option<&str>,
    ) -> Result<Self> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| Error::UrdfParse {
            source_name: source_name.to_string(),
            message: e.to_string(),
        })?;
        Converter::new(&robot, source_name)?.convert(tool_link)
    }
}

struct Converter<'a> {
    robot: &'a urdf_rs::Robot,
    src: &'a str,
    /// child link name → index of the joint that has it as child
    parent_joint: HashMap<&'a str, usize>,
    root: &'a str,
}

impl<'a> Converter<'a> {
    fn new(robot: &'a urdf_rs::Robot, src: &'a str) -> Result<Self> {
        let structure = |message: String| Error::UrdfStructure {
            source_name: src.to_string(),
            message,
        };
        if robot.links.is_empty() {
            return Err(structure("the URDF has no <link>".into()));
        }
        let names: HashMap<&str, ()> = robot.links.iter().map(|l| (l.name.as_str(), ())).collect();
        let mut parent_joint = HashMap::new();
        for (i, j) in robot.joints.iter().enumerate() {
            for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
                if !names.contains_key(link.as_str()) {
                    return Err(structure(format!(
                        "joint '{}': {role} link '{link}' is not defined",
                        j.name
                    )));
                }
            }
            if parent_joint.insert(j.child.link.as_str(), i).is_some() {
                return Err(structure(format!(
                    "link '{}' is the child of more than one joint",
                    j.child.link
                )));
            }
            check_joint_numbers(j, src)?;
        }
        for l in &robot.links {
            check_link_numbers(l, src)?;
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !parent_joint.contains_key(n))
            .collect();
        if roots.len() != 1 {
            return Err(structure(format!(
                "a URDF tree has one root link, found {}: {}",
                roots.len(),
                roots.join(", ")
            )));
        }
        let conv = Converter {
            robot,
            src,
            parent_joint,
            root: roots[0],
        };
        // Reject cycles: every link must reach the root.
        for l in &robot.links {
            conv.path_to(&l.name)?;
        }
        Ok(conv)
    }

    /// Joint indices from the root to `link`, root first.
    fn path_to(&self, link: &str) -> Result<Vec<usize>> {
        let mut path = Vec::new();
        let mut cur = link;
        while let Some(&j) = self.parent_joint.get(cur) {
            path.push(j);
            if path.len() > self.robot.joints.len() {
                return Err(Error::UrdfStructure {
                    source_name: self.src.to_string(),
                    message: format!("the joints above link '{link}' form a cycle"),
                });
            }
            cur = &self.robot.joints[j].parent.link;
        }
        path.reverse();
        Ok(path)
    }

    fn choose_tool(&self, requested: Option<&str>) -> Result<String> {
        let has = |n: &str| self.robot.links.iter().any(|l| l.name == n);
        if let Some(t) = requested {
            if !has(t) {
                return Err(Error::UrdfStructure {
                    source_name: self.src.to_string(),
                    message: format!("tool link '{t}' is not defined"),
                });
            }
            return Ok(t.to_string());
        }
        for n in [TOOL_LINK, FLANGE_LINK] {
            if has(n) {
                return Ok(n.to_string());
            }
        }
        // Deepest link reached through revolute/continuous/fixed joints only, most movable first.
        let mut best: Option<(usize, usize, &str)> = None;
        for l in &self.robot.links {
            let path = self.path_to(&l.name)?;
            let kinds: Vec<&urdf_rs::JointType> = path
                .iter()
                .map(|&j| &self.robot.joints[j].joint_type)
                .collect();
            use urdf_rs::JointType::*;
            if kinds
                .iter()
                .any(|k| !matches!(k, Revolute | Continuous | Fixed))
            {
                continue;
            }
            let movable = kinds.iter().filter(|k| !matches!(k, Fixed)).count();
            let key = (movable, path.len(), l.name.as_str());
            if best.is_none_or(|b| (key.0, key.1) > (b.0, b.1)) {
                best = Some(key);
            }
        }
        Ok(best.map(|b| b.2).unwrap_or(self.root).to_string())
    }

    fn convert(&self, tool_request: Option<&str>) -> Result<RobotModel> {
        let tool_link = self.choose_tool(tool_request)?;
        let path = self.path_to(&tool_link)?;
        let joints = &self.robot.joints;

        // Walk the path: fixed joints accumulate into the next origin.
        let mut acc = Pose::identity();
        let mut chain_joints: Vec<ChainJoint> = Vec::new();
        let mut flange: Option<(Pose, String)> = None;
        for &ji in &path {
            let j = &joints[ji];
            let origin = acc * urdf_pose(&j.origin);
            use urdf_rs::JointType::*;
            match j.joint_type {
                Fixed => {
                    acc = origin;
                    if j.child.link == FLANGE_LINK && chain_joints.len() == 6 {
                        flange = Some((acc, j.child.link.clone()));
                    }
                }
                Revolute | Continuous => {
                    let axis = axis_of(j, self.src)?;
                    let (lower, upper) = if j.joint_type == Continuous {
                        (f64::NEG_INFINITY, f64::INFINITY)
                    } else {
                        if j.limit.lower >= j.limit.upper {
                            return Err(Error::UrdfStructure {
                                source_name: self.src.to_string(),
                                message: format!(
                                    "joint '{}': lower limit {} is not below upper limit {}",
                                    j.name, j.limit.lower, j.limit.upper
                                ),
                            });
                        }
                        (j.limit.lower, j.limit.upper)
                    };
                    let velocity_limit = if j.limit.velocity > 0.0 {
                        j.limit.velocity
                    } else {
                        f64::INFINITY
                    };
                    let mut joint =
                        ChainJoint::new(j.name.clone(), j.child.link.clone(), origin, axis);
                    (joint.lower, joint.upper) = (lower, upper);
                    joint.velocity_limit = velocity_limit;
                    chain_joints.push(joint);
                    acc = Pose::identity();
                }
                _ => {
                    return Err(Error::UnsupportedJoint {
                        source_name: self.src.to_string(),
                        joint: j.name.clone(),
                        kind: format!("{:?}", j.joint_type).to_lowercase(),
                    })
                }
            }
        }
        if chain_joints.len() != 6 {
            return Err(Error::ChainLength {
                source_name: self.src.to_string(),
                found: chain_joints.len(),
                root: self.root.to_string(),
                tool: tool_link,
                joints: chain_joints
                    .iter()
                    .map(|j| j.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        let (flange_in_joint6, flange_link) =
            flange.unwrap_or_else(|| (Pose::identity(), chain_joints[5].child_link.clone()));
        let tool_in_flange = flange_in_joint6.inverse() * acc;
        let chain_joints: [ChainJoint; 6] = chain_joints
            .try_into()
            .expect("exactly six joints, checked above");
        let chain = Chain {
            base_link: self.root.to_string(),
            flange_link,
            tool_link,
            joints: chain_joints,
            flange_in_joint6,
            tool_in_flange,
            tool_in_joint6: Chain::fixed_tool_offset(&flange_in_joint6, &tool_in_flange),
        };

        let (attachments, visuals) = self.attachments(&path)?;
        Ok(RobotModel {
            name: self.robot.name.clone(),
            chain,
            attachments,
            visuals,
        })
    }

    /// Places every link on a chain frame, behind at most one prismatic finger joint.
    fn attachments(&self, chain_path: &[usize]) -> Result<(Vec<Attachment>, Vec<Visual>)> {
        let joints = &self.robot.joints;
        let materials: HashMap<&str, [f64; 4]> = self
            .robot
            .materials
            .iter()
            .filter_map(|m| m.color.as_ref().map(|c| (m.name.as_str(), c.rgba.0)))
            .collect();
        let mut attachments = Vec::new();
        let mut visuals = Vec::new();
        for link in &self.robot.links {
            let path = self.path_to(&link.name)?;
            let shared = path
                .iter()
                .zip(chain_path)
                .take_while(|(a, b)| a == b)
                .count();
            let chain_frame = chain_path[..shared]
                .iter()
                .filter(|&&j| joints[j].joint_type != urdf_rs::JointType::Fixed)
                .count();
            // Fixed joints on the chain path after the last revolute one before `shared`.
            let mut offset = Pose::identity();
            for &j in chain_path[..shared].iter().rev() {
                if joints[j].joint_type != urdf_rs::JointType::Fixed {
                    break;
                }
                offset = urdf_pose(&joints[j].origin) * offset;
            }
            let mut finger: Option<FingerJoint> = None;
            let mut after = Pose::identity();
            let mut placeable = true;
            for &j in &path[shared..] {
                let jt = &joints[j];
                let o = urdf_pose(&jt.origin);
                match (&jt.joint_type, &finger) {
                    (urdf_rs::JointType::Fixed, None) => offset *= o,
                    (urdf_rs::JointType::Fixed, Some(_)) => after *= o,
                    (urdf_rs::JointType::Prismatic, None) => {
                        finger = Some(FingerJoint {
                            name: jt.name.clone(),
                            origin: o,
                            axis: axis_of(jt, self.src)?,
                            lower: jt.limit.lower,
                            upper: jt.limit.upper,
                            mimic: jt.mimic.as_ref().map(|m| {
                                (
                                    m.joint.clone(),
                                    m.multiplier.unwrap_or(1.0),
                                    m.offset.unwrap_or(0.0),
                                )
                            }),
                        })
                    }
                    _ => placeable = false,
                }
            }
            if !placeable {
                continue; // behind movable joints clf does not model; not drawn
            }
            if let Some(f) = finger.as_mut() {
                f.origin *= after; // fold trailing fixed joints (finger q moves along `axis`)
            }
            attachments.push(Attachment {
                link: link.name.clone(),
                chain_frame,
                offset,
                finger,
            });
            for v in &link.visual {
                let rgba = v
                    .material
                    .as_ref()
                    .and_then(|m| {
                        m.color
                            .as_ref()
                            .map(|c| c.rgba.0)
                            .or_else(|| materials.get(m.name.as_str()).copied())
                    })
                    .unwrap_or([0.6, 0.6, 0.6, 1.0]);
                visuals.push(Visual {
                    link: link.name.clone(),
                    origin: urdf_pose(&v.origin),
                    geometry: geometry_of(&v.geometry),
                    rgba,
                });
            }
        }
        Ok((attachments, visuals))
    }
}

fn urdf_pose(p: &urdf_rs::Pose) -> Pose {
    pose_from_xyz_rpy(p.xyz.0, p.rpy.0)
}

fn axis_of(j: &urdf_rs::Joint, src: &str) -> Result<Unit<Vector3<f64>>> {
    let a = Vector3::from(j.axis.xyz.0);
    let n = a.norm();
    if n < 1e-9 {
        return Err(Error::UrdfStructure {
            source_name: src.to_string(),
            message: format!("joint '{}': axis is zero", j.name),
        });
    }
    Ok(Unit::new_unchecked(a / n))
}

fn geometry_of(g: &urdf_rs::Geometry) -> Geometry {
    match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box { size: size.0 },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius: *radius },
        urdf_rs::Geometry::Mesh { filename, scale } => Geometry::Mesh {
            filename: filename.clone(),
            scale: scale.as_ref().map(|s| s.0).unwrap_or([1.0; 3]),
        },
    }
}

fn non_finite(src: &str, what: String, value: f64) -> Error {
    Error::NonFinite {
        context: src.to_string(),
        field: what,
        value,
    }
}

fn check_joint_numbers(j: &urdf_rs::Joint, src: &str) -> Result<()> {
    let fields = [
        ("origin xyz", &j.origin.xyz.0[..]),
        ("origin rpy", &j.origin.rpy.0[..]),
        ("axis xyz", &j.axis.xyz.0[..]),
        ("limit velocity", std::slice::from_ref(&j.limit.velocity)),
    ];
    for (name, values) in fields {
        if let Some(&v) = values.iter().find(|v| !v.is_finite()) {
            return Err(non_finite(src, format!("joint '{}' {name}", j.name), v));
        }
    }
    for (name, v) in [
        ("limit lower", j.limit.lower),
        ("limit upper", j.limit.upper),
    ] {
        if v.is_nan() {
            return Err(non_finite(src, format!("joint '{}' {name}", j.name), v));
        }
    }
    Ok(())
}

fn check_link_numbers(l: &urdf_rs::Link, src: &str) -> Result<()> {
    for (k, v) in l.visual.iter().enumerate() {
        let mut nums: Vec<f64> = v
            .origin
            .xyz
            .0
            .iter()
            .chain(v.origin.rpy.0.iter())
            .copied()
            .collect();
        match &v.geometry {
            urdf_rs::Geometry::Box { size } => nums.extend(size.0),
            urdf_rs::Geometry::Cylinder { radius, length }
            | urdf_rs::Geometry::Capsule { radius, length } => nums.extend([*radius, *length]),
            urdf_rs::Geometry::Sphere { radius } => nums.push(*radius),
            urdf_rs::Geometry::Mesh { .. } => {}
        }
        if let Some(&x) = nums.iter().find(|x| !x.is_finite()) {
            return Err(non_finite(src, format!("link '{}' visual {k}", l.name), x));
        }
    }
    Ok(())
}
