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
!> SPH sums. This is wall_model = 'repulsive', the paper's boundary.
!>
!> wall_model = 'ghost' (default) adds what the repulsive walls lack: the fluid lattice continued
!> ceiling(2 h/dx) layers behind each wall, as ghost particles that complete the kernel support of
!> near-wall particles in the pressure, viscosity and continuity sums. A ghost k seen by particle i
!> takes i's density and phase, zero velocity and the hydrostatically extrapolated pressure
!>   p_k = p_i + rho_i g (y_i - y_k)
!> (the local form of the extrapolation of Adami, Hu & Adams 2012, JCP 231:7057), so a fluid at rest
!> feels the exact hydrostatic gradient up to the wall and no kernel-truncation push into it. The
!> repulsive force then acts only as a backstop against penetration: same R, P, but with the range
!> dx/2 (the initial stand-off) instead of 2h and full strength (eps = 1), so it is zero for a fluid
!> at rest on the lattice; for a particle approaching at u_perp, A is raised to u_perp^2/(dx/2) so
!> the barrier's work exceeds u_perp^2/2 (air squeezed out between a jet and a wall arrives at tens
!> of m/s and went through the 0.01 c^2/h barrier). Ghosts cost one extra neighbour pass over the particles near walls.
!> Gather over fluid particles, OpenMP, no atomics.
module sph2p_boundary
  use sph2p_kinds, only: dp, pi
  use sph2p_model, only: model_t
  use sph2p_state, only: state_t
  use sph2p_neighbours, only: row_range
  use sph2p_kernel, only: kernel_fac
  implicit none
  private
  public :: wall_forces

contains

  !> Add the wall forces (m/s^2) to ax, ay (and the ghost continuity term to drho) near walls.
  subroutine wall_forces(m, s)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    integer :: i, k, dj, lo, hi, ph
    real(dp) :: xi, yi, dxk, dyk, psi, xi_t, qw, rr, pp, ez, eu, z, uperp, a, fx, fy, h2, c0
    real(dp) :: range, r2, fac, pk, pt, vdr, mu, mk, dri, mumx, rhoi, pri, ci, ui, vi
    logical :: ghost

    if (s%nw == 0 .and. s%ng == 0) return
    ghost = m%ghost_on
    range = 2.0_dp*m%h
    if (ghost) range = 0.5_dp*m%dx
    !$omp parallel do schedule(dynamic, 64) default(none) shared(m, s, range, ghost) &
    !$omp private(i, k, dj, lo, hi, ph, xi, yi, dxk, dyk, psi, xi_t, qw, rr, pp, ez, eu, z, uperp, a, &
    !$omp   fx, fy, c0, r2, fac, pk, pt, vdr, mu, mk, dri, mumx, rhoi, pri, ci, ui, vi, h2)
    do i = 1, s%nf
      xi = s%x(i); yi = s%y(i)
      fx = 0; fy = 0
      if (ghost) then
        ! ghost pressure layers: pressure, artificial viscosity and continuity against a wall at rest
        rhoi = s%rho(i); pri = s%p(i); ci = s%cs(i); ui = s%u(i); vi = s%v(i)
        mk = rhoi*m%vol0
        dri = 0; mumx = s%mumax(i)
        do dj = -1, 1
          call row_range(s%g, s%g%gstart, s%cell(i), dj, lo, hi)
          do k = lo, hi
            dxk = xi - s%xg(k); dyk = yi - s%yg(k)
            r2 = dxk*dxk + dyk*dyk
            if (r2 >= m%support2) cycle
            fac = kernel_fac(m%kern, sqrt(r2)*m%hinv, m%agrad, m%h)
            pk = pri + rhoi*m%gravity*(yi - s%yg(k))
            pt = (m%psign(s%phase(i))*pri + pk)/(rhoi*rhoi)
            vdr = ui*dxk + vi*dyk
            mu = m%h*vdr/(r2 + m%eta2)
            mumx = max(mumx, abs(mu))
            if (vdr < 0.0_dp) pt = pt - m%alpha_pair(s%phase(i), s%phase(i))*ci*mu/rhoi
            fx = fx - mk*pt*fac*dxk
            fy = fy - mk*pt*fac*dyk
            dri = dri + m%vol0*vdr*fac
          end do
        end do
        s%drho(i) = s%drho(i) + rhoi*dri
        s%mumax(i) = mumx
      end if
      h2 = range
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
          if (ghost) then
            ! backstop only: full strength inside the initial stand-off dx/2, and never weaker than
            ! what stops the approach: the barrier's work A psi0 4/3 must exceed u_perp^2/2
            a = 0.01_dp*s%cs(i)**2/m%h
            uperp = s%u(i)*s%wnx(k) + s%v(i)*s%wny(k)
            if (uperp < 0.0_dp) a = max(a, uperp*uperp/h2)
            rr = a*(1.0_dp - qw)/sqrt(qw)*0.5_dp*(1.0_dp + cos(pi*xi_t/s%wdb(k)))
            fx = fx + rr*s%wnx(k); fy = fy + rr*s%wny(k)
            cycle
          end if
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
