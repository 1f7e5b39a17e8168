//! FK, the Jacobian, RNEA, CRBA, forward dynamics, an integrator step and an
//! IK solve into a caller's buffer allocate nothing on the heap (counted by a
//! global allocator, per thread).

use nalgebra::Vector3;
use proguide::robot::{tool_offset, Chain, IkConfig, IkSolver, IkTarget, Integrator};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

#[test]
fn per_call_algorithms_do_not_allocate() {
    let c = Chain::iiwa14();
    let tool = tool_offset(0.225);
    let solver = IkSolver::new(&c, tool, IkConfig::default()).unwrap();
    let target = IkTarget::ToolDown(Vector3::new(0.55, 0.1, 0.25));
    let seed = [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0];
    let mut q = [0.3, -0.4, 0.5, -1.1, 0.2, 0.7, -0.3];
    let mut qd = [0.1; 7];
    let qdd = [0.5; 7];
    let mut tau = [0.0; 7];
    let mut out = [0.0; 7];
    let before = allocations();
    let mut sink = 0.0;
    for _ in 0..10 {
        sink += c.tip_pose(&q).translation.vector.x;
        let (p, j) = c.tool_pose_and_jacobian(&q, &tool);
        sink += p.translation.vector.y + j[(0, 0)];
        sink += c.jacobian(&q)[(1, 1)];
        sink += c.joint_origins(&q).as_slice()[3].z;
        c.rnea(&q, &qd, &qdd, &mut tau);
        c.bias_forces(&q, &qd, &mut tau);
        sink += c.mass_matrix(&q)[(2, 2)];
        c.forward_dynamics(&q, &qd, &[1.0; 7], &mut out).unwrap();
        Integrator::Rk4
            .step(&c, 0.5, &[0.0; 7], 1e-3, &mut q, &mut qd)
            .unwrap();
        let r = solver.solve_into(&target, &seed, &mut out);
        sink += r.position_error;
    }
    let used = allocations() - before;
    assert!(sink.is_finite());
    assert_eq!(
        used, 0,
        "{used} heap allocations in the per-call algorithms"
    );
}
