//! The one adapter between the FE core's SI and the Rapier world's millimetres, milliseconds
//! and milligrams (docs §12.6: parry's capsule queries and f32/f64 round-off fail in SI
//! metres at insect scale). Derived units: force mN, torque mN·mm, velocity mm/ms = m/s,
//! density mg/mm³ = 1000 kg/m³, rotational stiffness mN·mm/rad, inertia mg·mm².

use rapier3d_f64::math::Vector;

pub const MM_PER_M: f64 = 1e3;
pub const MS_PER_S: f64 = 1e3;
pub const MG_PER_KG: f64 = 1e6;
/// N → mN.
pub const MN_PER_N: f64 = 1e3;
/// N·m → mN·mm.
pub const MNMM_PER_NM: f64 = 1e6;
/// kg/m³ → mg/mm³.
pub const MG_MM3_PER_KG_M3: f64 = 1e-3;
/// N·m·s/rad → mN·mm·ms/rad.
pub const MNMMMS_PER_NMS: f64 = 1e9;
/// kg·m² → mg·mm².
pub const MGMM2_PER_KGM2: f64 = 1e12;

#[inline]
pub fn m_to_mm(x_m: f64) -> f64 {
    x_m * MM_PER_M
}
#[inline]
pub fn mm_to_m(x_mm: f64) -> f64 {
    x_mm / MM_PER_M
}
#[inline]
pub fn s_to_ms(t_s: f64) -> f64 {
    t_s * MS_PER_S
}
#[inline]
pub fn kg_to_mg(m_kg: f64) -> f64 {
    m_kg * MG_PER_KG
}
#[inline]
pub fn mg_to_kg(m_mg: f64) -> f64 {
    m_mg / MG_PER_KG
}

/// A point or displacement [m] as a Rapier vector [mm].
#[inline]
pub fn point_m_to_mm(p_m: [f64; 3]) -> Vector {
    Vector::new(m_to_mm(p_m[0]), m_to_mm(p_m[1]), m_to_mm(p_m[2]))
}
/// A Rapier point [mm] in metres.
#[inline]
pub fn point_mm_to_m(p_mm: Vector) -> [f64; 3] {
    [mm_to_m(p_mm.x), mm_to_m(p_mm.y), mm_to_m(p_mm.z)]
}
/// A force [N] as a Rapier force [mN].
#[inline]
pub fn force_n_to_mn(f_n: [f64; 3]) -> Vector {
    Vector::new(f_n[0] * MN_PER_N, f_n[1] * MN_PER_N, f_n[2] * MN_PER_N)
}
/// A Rapier velocity [mm/ms] in m/s (the same number).
#[inline]
pub fn velocity_mm_ms_to_m_s(v: Vector) -> [f64; 3] {
    [v.x, v.y, v.z]
}
/// A torque [N·m] as a Rapier torque [mN·mm].
#[inline]
pub fn torque_nm_to_mnmm(t_nm: [f64; 3]) -> Vector {
    Vector::new(
        t_nm[0] * MNMM_PER_NM,
        t_nm[1] * MNMM_PER_NM,
        t_nm[2] * MNMM_PER_NM,
    )
}
/// Angular velocity: rad/ms → rad/s.
#[inline]
pub fn angvel_per_ms_to_per_s(w: Vector) -> [f64; 3] {
    [w.x * MS_PER_S, w.y * MS_PER_S, w.z * MS_PER_S]
}
/// Energy: 1 mg·mm²/ms² = 1 µJ.
pub const J_PER_MG_MM2_PER_MS2: f64 = 1e-6;
