!> sph2p_neighbours: cell-linked list with cells of the kernel support (2h). Each evaluation bins the
!> fluid particles and physically reorders every fluid array by (cell, particle id) with a stable
!> counting sort, so each cell is contiguous in memory and the order is a pure function of the
!> positions: results do not depend on history (resume) or on the thread count. The three cells of a
!> stencil row are contiguous too, so a particle's candidates are three index ranges.
module sph2p_neighbours
  use sph2p_kinds, only: dp
  use sph2p_state, only: state_t, grid_t
  implicit none
  private
  public :: grid_setup, sort_fluid, sort_walls, cell_of, row_range

contains

  !> Define a grid of cell size >= csize covering [xmin,xmax] x [ymin,ymax] (m).
  subroutine grid_setup(g, xmin, xmax, ymin, ymax, csize, stat)
    type(grid_t), intent(inout) :: g
    real(dp), intent(in) :: xmin, xmax, ymin, ymax, csize
    integer, intent(out) :: stat
    g%xmin = xmin; g%ymin = ymin; g%xmax = xmax; g%ymax = ymax
    g%ncx = max(1, floor((xmax - xmin)/csize))
    g%ncy = max(1, floor((ymax - ymin)/csize))
    g%csize = max((xmax - xmin)/g%ncx, (ymax - ymin)/g%ncy)
    g%csize = max(g%csize, csize)
    g%ncx = max(1, ceiling((xmax - xmin)/g%csize))
    g%ncy = max(1, ceiling((ymax - ymin)/g%csize))
    g%ncell = g%ncx*g%ncy
    if (allocated(g%cstart)) deallocate (g%cstart)
    if (allocated(g%wstart)) deallocate (g%wstart)
    if (allocated(g%gstart)) deallocate (g%gstart)
    allocate (g%cstart(g%ncell + 1), g%wstart(g%ncell + 1), g%gstart(g%ncell + 1), stat=stat)
  end subroutine grid_setup

  !> Cell index of point (x, y), or 0 when it lies outside the grid.
  pure function cell_of(g, x, y) result(c)
    type(grid_t), intent(in) :: g
    real(dp), intent(in) :: x, y
    integer :: c, ic, jc
    c = 0
    if (.not. (x >= g%xmin .and. x < g%xmax .and. y >= g%ymin .and. y < g%ymax)) return
    ic = min(g%ncx, int((x - g%xmin)/g%csize) + 1)
    jc = min(g%ncy, int((y - g%ymin)/g%csize) + 1)
    c = ic + (jc - 1)*g%ncx
  end function cell_of

  !> For a particle in cell c, the index range [lo, hi] of stencil row dj (-1, 0, 1) in start array st.
  pure subroutine row_range(g, st, c, dj, lo, hi)
    type(grid_t), intent(in) :: g
    integer, intent(in) :: st(:), c, dj
    integer, intent(out) :: lo, hi
    integer :: ic, jc, jr, c0, c1
    ic = mod(c - 1, g%ncx) + 1
    jc = (c - 1)/g%ncx + 1
    jr = jc + dj
    if (jr < 1 .or. jr > g%ncy) then
      lo = 1; hi = 0; return
    end if
    c0 = max(ic - 1, 1) + (jr - 1)*g%ncx
    c1 = min(ic + 1, g%ncx) + (jr - 1)*g%ncx
    lo = st(c0); hi = st(c1 + 1) - 1
  end subroutine row_range

  !> Bin and reorder all fluid arrays by (cell, id). bad = index (before sorting) of a particle
  !> outside the grid, 0 if none (then nothing is reordered).
  subroutine sort_fluid(s, bad)
    type(state_t), intent(inout) :: s
    integer, intent(out) :: bad
    integer :: k, c, n
    n = s%nf
    bad = 0
    associate (g => s%g)
      do k = 1, n
        c = cell_of(g, s%x(k), s%y(k))
        if (c == 0) then
          bad = k; return
        end if
        s%cell(k) = c
      end do
      ! iscr(id) = current position of particle id (ids are a permutation of 1..n): placing the
      ! particles in id order makes the order inside each cell the id order
      do k = 1, n
        s%iscr(s%id(k)) = k
      end do
      call counting_sort(g%ncell, s%cell(1:n), s%iscr(1:n), g%cstart, s%perm(1:n))
    end associate
    call permute_r(s%x); call permute_r(s%y); call permute_r(s%u); call permute_r(s%v)
    call permute_r(s%rho); call permute_r(s%mass); call permute_r(s%conc)
    call permute_r(s%xn); call permute_r(s%yn); call permute_r(s%un); call permute_r(s%vn)
    call permute_r(s%rhon); call permute_r(s%concn)
    call permute_i(s%phase); call permute_i(s%id); call permute_i(s%cell)
  contains
    subroutine permute_r(a)
      real(dp), intent(inout) :: a(:)
      integer :: kk
      do kk = 1, n
        s%rscr(kk) = a(s%perm(kk))
      end do
      a(1:n) = s%rscr(1:n)
    end subroutine permute_r
    subroutine permute_i(a)
      integer, intent(inout) :: a(:)
      integer :: kk
      do kk = 1, n
        s%iscr(kk) = a(s%perm(kk))
      end do
      a(1:n) = s%iscr(1:n)
    end subroutine permute_i
  end subroutine sort_fluid

  !> Sort the static wall particles and ghost particles by cell once per call; bad > 0 names a wall
  !> particle outside the grid (a ghost outside the grid is dropped silently: it lies beyond 2h).
  subroutine sort_walls(s, bad)
    type(state_t), intent(inout) :: s
    integer, intent(out) :: bad
    integer, allocatable :: perm(:)
    integer :: nkeep
    bad = 0
    call static_sort(s%g, s%xw, s%yw, s%g%wstart, perm, bad)
    if (bad > 0) return
    s%xw = s%xw(perm); s%yw = s%yw(perm); s%wnx = s%wnx(perm); s%wny = s%wny(perm); s%wdb = s%wdb(perm)
    if (s%ng > 0) then
      call static_sort(s%g, s%xg, s%yg, s%g%gstart, perm, nkeep)
      s%xg = s%xg(perm); s%yg = s%yg(perm); s%ng = size(perm)
    else
      s%g%gstart = 1
    end if
  end subroutine sort_walls

  !> Counting sort of static points by cell: st = cell starts, perm(new) = old. Points outside the grid
  !> are left out of perm; bad is the first of them (0 if none).
  subroutine static_sort(g, x, y, st, perm, bad)
    type(grid_t), intent(in) :: g
    real(dp), intent(in) :: x(:), y(:)
    integer, intent(inout) :: st(:)
    integer, allocatable, intent(out) :: perm(:)
    integer, intent(out) :: bad
    integer :: k, n, m
    integer, allocatable :: wc(:)
    n = size(x)
    bad = 0
    allocate (wc(n))
    m = 0
    do k = 1, n
      wc(k) = cell_of(g, x(k), y(k))
      if (wc(k) == 0 .and. bad == 0) bad = k
      if (wc(k) > 0) m = m + 1
    end do
    allocate (perm(m))
    call counting_sort(g%ncell, wc, pack([(k, k=1, n)], wc > 0), st, perm)
  end subroutine static_sort
  !> Stable counting sort by cell: the items visited in the given order (indices into cells) are
  !> placed cell by cell, perm(new) = old; st(c) = first new index of cell c, st(ncell+1) = size + 1.
  pure subroutine counting_sort(ncell, cells, order, st, perm)
    integer, intent(in) :: ncell, cells(:), order(:)
    integer, intent(out) :: st(:), perm(:)
    integer :: k, c
    st = 0
    do k = 1, size(order)
      st(cells(order(k)) + 1) = st(cells(order(k)) + 1) + 1
    end do
    st(1) = 1
    do c = 2, ncell + 1
      st(c) = st(c) + st(c - 1)
    end do
    do k = 1, size(order)
      c = cells(order(k))
      perm(st(c)) = order(k)
      st(c) = st(c) + 1
    end do
    do c = ncell + 1, 2, -1
      st(c) = st(c - 1)
    end do
    st(1) = 1
  end subroutine counting_sort
end module sph2p_neighbours
