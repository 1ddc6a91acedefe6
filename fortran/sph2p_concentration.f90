!> sph2p_concentration: convection-diffusion of a scalar C carried by the particles (advection is the
!> particle motion). Cleary & Monaghan (1999) / Aristodemo et al. (2010) Laplacian in the
!> volume-weighted form that stays stable across a 1000:1 interface (paper.md 2.8: the density ratios
!> swapped for volumes, so neither phase's density weights the flux):
!>   dC_i/dt = sum_j V0_j (D_i + D_j) (C_i - C_j) (r_ij . grad_i W_ij) / (r_ij^2 + eta^2),  eta^2 = 0.01 h^2
!> V0_j = dx^2 is the particle's nominal (initial) volume, equal in both phases, so the pair terms are
!> exactly antisymmetric and sum_i V0_i C_i is conserved to round-off; the weights are positive, so
!> under the explicit limit dt <= 0.125 h^2/D the scheme keeps C within its initial bounds.
!> Gather form, OpenMP; runs only when the case enables concentration.
module sph2p_concentration
  use sph2p_kinds, only: dp
  use sph2p_model, only: model_t
  use sph2p_state, only: state_t
  use sph2p_kernel, only: kernel_fac
  use sph2p_neighbours, only: row_range
  implicit none
  private
  public :: conc_rates

contains

  !> dconc (1/s) of every fluid particle.
  subroutine conc_rates(m, s)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    integer :: i, j, dj, lo, hi
    real(dp) :: xi, yi, ci, di, dxij, dyij, r2, fac, acc

    !$omp parallel do schedule(static) default(none) shared(m, s) &
    !$omp private(i, j, dj, lo, hi, xi, yi, ci, di, dxij, dyij, r2, fac, acc)
    do i = 1, s%nf
      xi = s%x(i); yi = s%y(i); ci = s%conc(i); di = m%diff(s%phase(i))
      acc = 0
      do dj = -1, 1
        call row_range(s%g, s%g%cstart, s%cell(i), dj, lo, hi)
        do j = lo, hi
          if (j == i) cycle
          dxij = xi - s%x(j); dyij = yi - s%y(j)
          r2 = dxij*dxij + dyij*dyij
          if (r2 >= m%support2) cycle
          fac = kernel_fac(m%kern, sqrt(r2)*m%hinv, m%agrad, m%h)
          acc = acc + (di + m%diff(s%phase(j)))*(ci - s%conc(j))*fac*r2/(r2 + m%eta2)
        end do
      end do
      s%dconc(i) = m%vol0*acc
    end do
    !$omp end parallel do
  end subroutine conc_rates
end module sph2p_concentration
