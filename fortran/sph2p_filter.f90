!> sph2p_filter: Shepard density filter applied to each phase separately (paper.md 2.3; SPHysics guide
!> eqs. 1.20-1.21): rho_i <- sum_{j in phase(i)} m_j W_ij / sum_{j in phase(i)} V_j W_ij (self included),
!> so the 1000:1 jump is never averaged. Gather form into a scratch array, OpenMP.
module sph2p_filter
  use sph2p_kinds, only: dp
  use sph2p_model, only: model_t
  use sph2p_state, only: state_t
  use sph2p_kernel, only: kernel_w
  use sph2p_neighbours, only: row_range
  implicit none
  private
  public :: shepard_filter

contains

  !> Replace rho of every fluid particle by its per-phase Shepard average (kg/m^3).
  subroutine shepard_filter(m, s)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    integer :: i, j, dj, lo, hi, phi
    real(dp) :: xi, yi, dxij, dyij, r2, w, num, den

    !$omp parallel do schedule(static) default(none) shared(m, s) &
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
end module sph2p_filter
