!> sph2p_kinds: working precision, named error codes and small shared constants.
!> Every other module uses dp = real64 and returns one of the ERR_* codes instead of stopping.
module sph2p_kinds
  use, intrinsic :: iso_fortran_env, only: real64, int64
  implicit none
  private
  public :: dp, i8, pi, ERR_OK, ERR_CASE, ERR_SOLVER, ERR_ALLOC, ERR_IO, MSG_LEN
  public :: PHASE_WALL, PHASE_WATER, PHASE_AIR, phase_name

  integer, parameter :: dp = real64
  integer, parameter :: i8 = int64
  real(dp), parameter :: pi = 3.14159265358979323846_dp

  integer, parameter :: ERR_OK = 0      !< success
  integer, parameter :: ERR_CASE = 1    !< bad case input (parameter named in the message)
  integer, parameter :: ERR_SOLVER = 2  !< NaN/Inf, density out of band, particle out of domain
  integer, parameter :: ERR_ALLOC = 3   !< allocation failure / too many particles
  integer, parameter :: ERR_IO = 4      !< file could not be read or written
  integer, parameter :: MSG_LEN = 512

  integer, parameter :: PHASE_WALL = 0, PHASE_WATER = 1, PHASE_AIR = 2

contains

  !> Human name of a phase code (0 wall, 1 water, 2 air).
  pure function phase_name(ph) result(s)
    integer, intent(in) :: ph
    character(len=5) :: s
    select case (ph)
    case (PHASE_WALL); s = 'wall'
    case (PHASE_WATER); s = 'water'
    case (PHASE_AIR); s = 'air'
    case default; s = '?'
    end select
  end function phase_name
end module sph2p_kinds
