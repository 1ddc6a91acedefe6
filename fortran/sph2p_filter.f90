!> sph2p_filter: density filters applied to each phase separately (paper.md 2.3), so the 1000:1 jump
!> is never averaged. Gather form into a scratch array, OpenMP; every shepard_every steps.
!>  'shepard' (SPHysics guide eqs. 1.20-1.21): rho_i <- sum_j m_j W_ij / sum_j V_j W_ij (same phase,
!>     self included). Zeroth order: where the support is one-sided (walls, free surface, interface)
!>     it averages a sloping density, so repeated filtering flattens the hydrostatic profile at the
!>     ends of a column (measured: the still tank's top water layer +10 %, bottom -15 % of rho g H
!>     after 3 s at dx = 0.05, growing with the number of steps).
!>  'mls' (default; Colagrossi & Landrini 2003, Dilts 1999): for water, first-order moving least squares,
!>     W_ij <- (b0 + b1 x_ji + b2 y_ji) W_ij with b from the 3x3 moment matrix of the same-phase
!>     neighbours, so linear density fields (hydrostatics) are kept exactly, also at boundaries.
!>     It falls back to Shepard where the neighbourhood is too thin to fit a plane (fewer than 6
!>     same-phase neighbours, or a near-singular moment matrix) or where the fit strays more than 1 %
!>     from the Shepard value: a plane through a few scattered air particles in a breaking flow can
!>     extrapolate to any density, while the hydrostatic slopes it exists for differ from the Shepard
!>     average by ~0.1 %. Air keeps the Shepard filter: its hydrostatic slope is 1000x smaller, and
!>     MLS on the scattered air of a plunging jet tore it (dam_break_wall at dx = 0.1 failed at
!>     T = 6.4 with MLS in the air and ran to T = 10 without).
module sph2p_filter
  use sph2p_kinds, only: dp, PHASE_WATER
  use sph2p_model, only: model_t
  use sph2p_state, only: state_t
  use sph2p_kernel, only: kernel_w
  use sph2p_neighbours, only: row_range
  implicit none
  private
  public :: shepard_filter, mls_filter

contains

  !> Replace rho of every fluid particle by its per-phase Shepard average (kg/m^3).
  subroutine shepard_filter(m, s)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    integer :: i, j, dj, lo, hi, phi
    real(dp) :: xi, yi, dxij, dyij, r2, w, num, den

    !$omp parallel do schedule(dynamic, 64) default(none) shared(m, s) &
    !$omp private(i, j, dj, lo, hi, phi, xi, yi, dxij, dyij, r2, w, num, den)
    do i = 1, s%nf
      xi = s%x(i); yi = s%y(i); phi = s%phase(i)
      num = s%mass(i)*m%w0; den = s%mass(i)/s%rho(i)*m%w0
      do dj = -1, 1
        call row_range(s%g, s%g%cstart, s%cell(i), dj, lo, hi)
        do j = lo, hi
          if (j == i .or. s%phase(j) /= phi) cycle
          dxij = xi - s%x(j); dyij = yi - s%y(j)
          r2 = dxij*dxij + dyij*dyij
          if (r2 >= m%support2) cycle
          w = kernel_w(m%kern, sqrt(r2)*m%hinv, m%akern)
          num = num + s%mass(j)*w
          den = den + s%mass(j)/s%rho(j)*w
        end do
      end do
      s%rscr(i) = num/den
    end do
    !$omp end parallel do
    s%rho(1:s%nf) = s%rscr(1:s%nf)
  end subroutine shepard_filter
  !> Replace rho of every fluid particle by its per-phase first-order MLS estimate (kg/m^3).
  subroutine mls_filter(m, s)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    integer :: i, j, dj, lo, hi, phi
    real(dp) :: xi, yi, dxj, dyj, r2, w, vw, a(6), b0, b1, b2, det, c11, c12, c13, num, den
    integer :: nnb

    !$omp parallel do schedule(dynamic, 64) default(none) shared(m, s) &
    !$omp private(i, j, dj, lo, hi, phi, xi, yi, dxj, dyj, r2, w, vw, a, b0, b1, b2, det, c11, c12, &
    !$omp   c13, num, den, nnb)
    do i = 1, s%nf
      xi = s%x(i); yi = s%y(i); phi = s%phase(i)
      ! symmetric moment matrix [1 x y; x xx xy; y xy yy] (V W weighted), stored as a(1:6)
      vw = s%mass(i)/s%rho(i)*m%w0
      a = [vw, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp, 0.0_dp]
      nnb = 0
      do dj = -1, 1
        call row_range(s%g, s%g%cstart, s%cell(i), dj, lo, hi)
        do j = lo, hi
          if (j == i .or. s%phase(j) /= phi) cycle
          dxj = s%x(j) - xi; dyj = s%y(j) - yi
          r2 = dxj*dxj + dyj*dyj
          if (r2 >= m%support2) cycle
          vw = s%mass(j)/s%rho(j)*kernel_w(m%kern, sqrt(r2)*m%hinv, m%akern)
          a = a + vw*[1.0_dp, dxj, dyj, dxj*dxj, dxj*dyj, dyj*dyj]
          nnb = nnb + 1
        end do
      end do
      ! first column of the inverse by cofactors
      c11 = a(4)*a(6) - a(5)*a(5)
      c12 = -(a(2)*a(6) - a(5)*a(3))
      c13 = a(2)*a(5) - a(4)*a(3)
      det = a(1)*c11 + a(2)*c12 + a(3)*c13
      if (phi == PHASE_WATER .and. nnb >= 6 .and. abs(det) > 1.0e-3_dp*abs(a(1)*c11) .and. &
          abs(c11) > 0.0_dp) then
        b0 = c11/det; b1 = c12/det; b2 = c13/det
      else
        b0 = 1.0_dp/a(1); b1 = 0; b2 = 0
      end if
      num = b0*s%mass(i)*m%w0
      den = s%mass(i)*m%w0/a(1)      ! the Shepard value, accumulated alongside
      do dj = -1, 1
        call row_range(s%g, s%g%cstart, s%cell(i), dj, lo, hi)
        do j = lo, hi
          if (j == i .or. s%phase(j) /= phi) cycle
          dxj = s%x(j) - xi; dyj = s%y(j) - yi
          r2 = dxj*dxj + dyj*dyj
          if (r2 >= m%support2) cycle
          w = kernel_w(m%kern, sqrt(r2)*m%hinv, m%akern)
          num = num + (b0 + b1*dxj + b2*dyj)*w*s%mass(j)
          den = den + w*s%mass(j)/a(1)
        end do
      end do
      if (abs(num - den) > 0.01_dp*den) num = den
      s%rscr(i) = num
    end do
    !$omp end parallel do
    s%rho(1:s%nf) = s%rscr(1:s%nf)
  end subroutine mls_filter
end module sph2p_filter
