!> sph2p_surface: the colour-function normals of CSF surface tension (Morris 2000).
!>   colour c = 1 in water, 0 in air (raw, unsmoothed values)
!>   n_i = sum_j V_j (c_j - c_i) grad_i W_ij      (only pairs of different phases contribute)
!>   N_i = 1 if |n_i| > normal_eps/h;  nh_i = n_i/|n_i| if N_i, else 0
!> The curvature (divergence of nh with Morris' renormalisation) and the force sigma kappa n / rho are
!> gathered in the main pair loop (sph2p_forces), which already visits every neighbour.
!> Gather form, OpenMP over i. Runs only when the scene has air and surface tension is on.
module sph2p_surface
  use sph2p_kinds, only: dp
  use sph2p_model, only: model_t
  use sph2p_state, only: state_t
  use sph2p_kernel, only: kernel_fac
  use sph2p_neighbours, only: row_range
  implicit none
  private
  public :: interface_normals

contains

  !> Colour gradient cnx, cny (1/m), unit normals nhx, nhy and validity nvalid of every fluid particle.
  subroutine interface_normals(m, s)
    type(model_t), intent(in) :: m
    type(state_t), intent(inout) :: s
    integer :: i, j, dj, lo, hi, phi
    real(dp) :: xi, yi, dxij, dyij, r2, fac, nxi, nyi, dc, nn

    !$omp parallel do schedule(dynamic, 64) default(none) shared(m, s) &
    !$omp private(i, j, dj, lo, hi, phi, xi, yi, dxij, dyij, r2, fac, nxi, nyi, dc, nn)
    do i = 1, s%nf
      xi = s%x(i); yi = s%y(i); phi = s%phase(i)
      nxi = 0; nyi = 0
      dc = 1.0_dp
      if (phi == 1) dc = -1.0_dp     ! c_j - c_i for a neighbour of the other phase
      do dj = -1, 1
        call row_range(s%g, s%g%cstart, s%cell(i), dj, lo, hi)
        do j = lo, hi
          if (s%phase(j) == phi) cycle
          dxij = xi - s%x(j); dyij = yi - s%y(j)
          r2 = dxij*dxij + dyij*dyij
          if (r2 >= m%support2) cycle
          fac = kernel_fac(m%kern, sqrt(r2)*m%hinv, m%agrad, m%h)*s%vol(j)*dc
          nxi = nxi + fac*dxij; nyi = nyi + fac*dyij
        end do
      end do
      s%cnx(i) = nxi; s%cny(i) = nyi
      nn = sqrt(nxi*nxi + nyi*nyi)
      if (nn > m%normal_thresh) then
        s%nvalid(i) = .true.; s%nhx(i) = nxi/nn; s%nhy(i) = nyi/nn
      else
        s%nvalid(i) = .false.; s%nhx(i) = 0; s%nhy(i) = 0
      end if
    end do
    !$omp end parallel do
  end subroutine interface_normals
end module sph2p_surface
