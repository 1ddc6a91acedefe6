!> sph2p_boundary: repulsive-force walls (Monaghan & Kos 1999, with the Rogers & Dalrymple depth and
!> velocity factor as in the SPHysics guide, eqs. 2.12-2.18). Force per unit mass on a fluid particle
!> from a wall particle k with inward normal n_k and along-wall spacing db_k:
!>   f = n_k R(psi) P(xi) eps(z, u_perp)
!>   R = A (1 - qw)/sqrt(qw), qw = psi/(2h), A = 0.01 c_i^2 / h      (psi: distance normal to the wall)
!>   P = (1 + cos(pi xi/db))/2 for |xi| < db                         (xi: distance along the wall)
!>   (pi, not the 2 pi printed in some write-ups: with pi the two nearest wall particles' P sum to
!>   exactly 1 wherever the fluid particle is along a straight wall, the property Monaghan & Kos want)
!>   eps(z) = 0.02 above the still level h_ref, |z/h_ref| + 0.02 below it, 1 deeper than h_ref
!>   eps(u) = 0 when leaving the wall, |20 u_perp|/c0 when approaching (capped at 1)
!> Air particles feel the same force with their own sound speed. Wall particles take no part in the
!> SPH sums. Gather over fluid particles, OpenMP, no atomics.
module sph2p_boundary
  use sph2p_kinds, only: dp, pi
  use sph2p_model, only: model_t
  use sph2p_state, only: state_t
  use sph2p_neighbours, only: row_range
  implicit none
  private
  public :: wall_forces

contains

  !> Add the wall repulsion (m/s^2) to ax, ay of every fluid particle near a wall.
  subroutine wall_forces(m, s)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    integer :: i, k, dj, lo, hi, ph
    real(dp) :: xi, yi, dxk, dyk, psi, xi_t, qw, rr, pp, ez, eu, z, uperp, a, fx, fy, h2, c0

    if (s%nw == 0) return
    h2 = 2.0_dp*m%h
    !$omp parallel do schedule(static) default(none) shared(m, s, h2) &
    !$omp private(i, k, dj, lo, hi, ph, xi, yi, dxk, dyk, psi, xi_t, qw, rr, pp, ez, eu, z, uperp, a, &
    !$omp   fx, fy, c0)
    do i = 1, s%nf
      xi = s%x(i); yi = s%y(i)
      fx = 0; fy = 0
      do dj = -1, 1
        call row_range(s%g, s%g%wstart, s%cell(i), dj, lo, hi)
        do k = lo, hi
          dxk = xi - s%xw(k); dyk = yi - s%yw(k)
          psi = dxk*s%wnx(k) + dyk*s%wny(k)
          if (psi <= 0.0_dp .or. psi >= h2) cycle
          xi_t = abs(-dxk*s%wny(k) + dyk*s%wnx(k))
          if (xi_t >= s%wdb(k)) cycle
          ph = s%phase(i)
          c0 = m%c0(ph)
          qw = max(psi/h2, 1.0e-3_dp)
          a = 0.01_dp*s%cs(i)**2/m%h
          rr = a*(1.0_dp - qw)/sqrt(qw)
          pp = 0.5_dp*(1.0_dp + cos(pi*xi_t/s%wdb(k)))
          z = yi - m%h_ref
          if (z >= 0.0_dp) then
            ez = 0.02_dp
          else if (-z <= m%h_ref) then
            ez = abs(z/m%h_ref) + 0.02_dp
          else
            ez = 1.0_dp
          end if
          uperp = s%u(i)*s%wnx(k) + s%v(i)*s%wny(k)
          if (uperp > 0.0_dp) then
            eu = 0.0_dp
          else
            eu = min(1.0_dp, abs(20.0_dp*uperp)/c0)
          end if
          rr = rr*pp*(ez + eu)
          fx = fx + rr*s%wnx(k); fy = fy + rr*s%wny(k)
        end do
      end do
      s%ax(i) = s%ax(i) + fx
      s%ay(i) = s%ay(i) + fy
    end do
    !$omp end parallel do
  end subroutine wall_forces
end module sph2p_boundary
