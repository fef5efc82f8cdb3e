//! The grasping pipeline of Weisz & Allen 2012, Sec. II-A (approach, pre-shape, close), and
//! the geometric primitives its phases are built on.

pub mod collision;
