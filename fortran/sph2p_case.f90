!> sph2p_case: reading and writing a case (namelist group &sph2p) and its validation. The parameters,
!> their defaults and the option constants are generated from the one table (python/sph2p/schema.py)
!> into sph2p_params (case_t) and the namelist include files by tools/gen_params.py; this module adds
!> the name <-> code translation of options and the checks across parameters (blocks inside the tank,
!> periodic sides without walls). Options become integer codes here, once, so no loop compares strings.
module sph2p_case
  use sph2p_kinds, only: dp, ERR_OK, ERR_CASE, ERR_IO, MSG_LEN, real_str, int_str, lower
  use sph2p_params
  implicit none
  private
  public :: case_t, MAXB, MAXV, case_read, case_parse, case_write, case_validate
  ! the option constants, re-exported for the modules that take them from here
  public :: IFACE_NONE, IFACE_GRENIER, IFACE_SURFACE_TENSION, IFACE_BOTH, WALL_REPULSIVE, WALL_GHOST, &
            SHAPE_NONE, SHAPE_RECT, SHAPE_CIRCLE

contains

  !> Read the namelist &sph2p from `path` into c (defaults for absent entries) and validate it.
  subroutine case_read(path, c, ierr, msg)
    character(len=*), intent(in) :: path
    type(case_t), intent(out) :: c
    integer, intent(out) :: ierr
    character(len=MSG_LEN), intent(out) :: msg
    character(len=4096), allocatable :: lines(:)
    call read_lines(path, lines, ierr, msg)
    if (ierr /= ERR_OK) return
    call case_parse(lines, path, c, ierr, msg)
    if (ierr /= ERR_OK) return
    call case_validate(c, ierr, msg)
  end subroutine case_read

  !> The case the lines of a case file hold (`source` names them in messages), not validated: the
  !> one reading of a case file, the solver's and (through the API) Python's, so both entry points
  !> give a file the same verdict. Refused: text outside the group, a second group (text_check),
  !> a value not of its parameter's kind or a null one (items_check), and whatever gfortran's
  !> namelist read refuses, with the first assignment that does not read on its own named
  !> (diagnose).
  subroutine case_parse(lines, source, c, ierr, msg)
    character(len=*), intent(in) :: lines(:)
    character(len=*), intent(in) :: source
    type(case_t), intent(out) :: c
    integer, intent(out) :: ierr
    character(len=MSG_LEN), intent(out) :: msg
    include 'sph2p_nml_decl.inc'
    integer :: nml_k  ! the index of the array loops of sph2p_nml_from.inc / sph2p_nml_to.inc
    integer :: ios
    character(len=400) :: iom
    type(case_t) :: d

    ierr = ERR_OK; msg = ''
    include 'sph2p_nml_from.inc'
    call text_check(source, lines, ierr, msg)  ! what gfortran's namelist read lets pass, Python not
    if (ierr /= ERR_OK) return
    ! each line one record of an internal file: no scratch copy on the disk (a full disk cannot
    ! turn into a misleading "end of file"), and a final '/' without a newline reads too
    read (lines, nml=sph2p, iostat=ios, iomsg=iom)
    if (ios /= 0) then
      ierr = ERR_CASE
      msg = 'cannot read namelist &sph2p in '//trim(source)//': '//trim(iom)
      call diagnose(lines, source, msg)
      return
    end if
    include 'sph2p_nml_to.inc'
  end subroutine case_parse

  !> Refuse, as Python's reader does, what gfortran's namelist read lets pass: text but comments
  !> before the group, another group, a second group &sph2p (gfortran reads the first) and '&'
  !> inside the group; then each assignment (items_check: its values, null ones among them). The
  !> text is scanned outside quotes, with the comments ('!' to the end of a line) left out; text
  !> after the group's '/' is ignored but for a group.
  subroutine text_check(path, lines, ierr, msg)
    character(len=*), intent(in) :: path
    character(len=*), intent(in) :: lines(:)
    integer, intent(out) :: ierr
    character(len=MSG_LEN), intent(out) :: msg
    character(len=:), allocatable :: t, o
    integer, allocatable :: starts(:)  ! where each line begins in t
    character :: q, ch
    integer :: i, k, n, groups, gs, ge
    logical :: inside
    ierr = ERR_OK; msg = ''
    ! the lines joined by blanks: quoted characters as 'q' (no syntax), comments left out, lower case;
    ! o: the same characters as written (a quote's delimiters and contents among them)
    t = ''; o = ''
    gs = 0; ge = 0
    q = ' '
    allocate (starts(size(lines)), stat=n)
    if (n /= 0) then
      ierr = ERR_IO; msg = trim(path)//': cannot hold the case text in memory'; return
    end if
    do n = 1, size(lines)
      starts(n) = len(t) + 1
      do i = 1, len_trim(lines(n))
        ch = lines(n) (i:i)
        if (q /= ' ') then
          if (ch == q) q = ' '
          t = t//'q'; o = o//ch
          cycle
        end if
        if (ch == '!') exit
        if (ch == '"' .or. ch == "'") then
          q = ch; t = t//'q'; o = o//ch; cycle
        end if
        t = t//lower(ch); o = o//ch
      end do
      t = t//' '; o = o//' '
    end do
    groups = 0; inside = .false.
    i = 1
    do while (i <= len(t))
      if (.not. inside .and. groups == 1 .and. t(i:i) /= '&') then
        i = i + 1; cycle  ! after the group: ignored (as gfortran's read does), but for a group
      end if
      if (.not. inside .and. t(i:i) /= ' ') then
        ! before the group only comments stand: a group's name, or the text is refused
        if (t(i:i) == '&') then
          k = i + 1
          do while (k <= len(t))
            if (.not. word_char(t(k:k))) exit
            k = k + 1
          end do
          if (t(i + 1:k - 1) == 'sph2p') then
            groups = groups + 1
            if (groups > 1) then
              ierr = ERR_CASE; msg = trim(path)//': the group &sph2p appears more than once'; return
            end if
            inside = .true.; gs = k; i = k; cycle
          end if
          ierr = ERR_CASE
          msg = trim(path)//': unknown namelist group &'//t(i + 1:k - 1)// &
                '; a case file holds one group &sph2p'
          return
        end if
        ierr = ERR_CASE
        msg = trim(path)//': text before the group &sph2p (line '//int_str(count(starts <= i))// &
              "); only comments (from '!') may stand before it"
        return
      end if
      if (inside .and. t(i:i) == '/') then
        inside = .false.; ge = i; i = i + 1; cycle
      end if
      if (inside .and. t(i:i) == '&') then
        ierr = ERR_CASE
        msg = trim(path)//": '&' inside the group &sph2p (line "//int_str(count(starts <= i))// &
              "); the group ends with '/'"
        return
      end if
      i = i + 1
    end do
    if (groups == 0) then
      ierr = ERR_CASE; msg = trim(path)//': no namelist group &sph2p ... / found'; return
    end if
    if (ge == 0) ge = len(t) + 1  ! no closing '/': gfortran's read reports it
    call items_check(path, t, o, starts, gs, ge - 1, ierr, msg)
  end subroutine text_check

  !> Each assignment in t(gs:ge), the group's body (t: quoted characters as 'q', lower case; o: as
  !> written), gives its parameter values of the parameter's kind (param_syntax): a real or integer
  !> literal (no NaN or Inf), a logical (t, f, .true., .false., .t., .f., true, false), a string
  !> in quotes (the standard's namelist form; gfortran also takes an unquoted word, f90nml reads
  !> a number there); one value for a scalar or an indexed element (gfortran puts a second value
  !> in the next element, f90nml drops it), at most the section's length for a section name(i:j)
  !> and the array's for a whole array; indices within the array; no null value (r* or two
  !> commas, or none at all: gfortran would keep the default). Unknown names are left to the read.
  subroutine items_check(path, t, o, starts, gs, ge, ierr, msg)
    character(len=*), intent(in) :: path, t, o
    integer, intent(in) :: starts(:), gs, ge
    integer, intent(out) :: ierr
    character(len=MSG_LEN), intent(out) :: msg
    integer, allocatable :: eq(:), ns(:)
    integer :: ne, k, i, j, p0, p1, a, b, s, nval, rep, idx, idx2, span, length, ios, stat, lpar
    character :: kind
    character(len=64) :: name
    character(len=:), allocatable :: item
    logical :: indexed, sep
    ierr = ERR_OK; msg = ''
    if (gs <= 0 .or. ge < gs) return
    ne = count([(t(i:i) == '=', i=gs, ge)])
    allocate (eq(ne), ns(ne + 1), stat=stat)
    if (stat /= 0) return  ! the read itself then judges the text
    ne = 0
    do i = gs, ge
      if (t(i:i) /= '=') cycle
      ne = ne + 1; eq(ne) = i
      j = i - 1  ! back over blanks, an index in parentheses, then the name
      do while (j > gs)
        if (t(j:j) /= ' ') exit
        j = j - 1
      end do
      if (t(j:j) == ')') then
        do while (j > gs)
          if (t(j:j) == '(') exit
          j = j - 1
        end do
        j = j - 1
        do while (j > gs)
          if (t(j:j) /= ' ') exit
          j = j - 1
        end do
      end if
      do while (j >= gs)
        if (.not. word_char(t(j:j))) exit
        j = j - 1
      end do
      ns(ne) = j + 1
    end do
    ns(ne + 1) = ge + 1
    do k = 1, ne
      item = trim(adjustl(o(ns(k):ns(k + 1) - 1)))
      if (len(item) > 60) item = item(1:57)//'...'
      ! the name and its index
      lpar = index(t(ns(k):eq(k) - 1), '(')
      indexed = lpar > 0
      if (indexed) then
        name = t(ns(k):ns(k) + lpar - 2)
      else
        name = t(ns(k):eq(k) - 1)
      end if
      name = adjustl(name)
      call param_syntax(trim(name), kind, length)
      if (kind == ' ') cycle  ! not a parameter: the read names it
      idx2 = 0; span = 1
      if (indexed) then
        a = ns(k) + lpar; b = index(t(a:eq(k) - 1), ')') + a - 2
        if (length == 0) then
          call refuse(trim(name)//' is a scalar, not an array: give it without an index')
          return
        end if
        ! name(i) or the section name(i:j)
        s = index(t(a:b), ':')
        if (s > 0) then
          s = a + s - 1
          read (t(s + 1:b), *, iostat=ios) idx2
          if (ios /= 0 .or. verify(trim(adjustl(t(s + 1:b))), '0123456789') /= 0) idx2 = -1
          b = s - 1
        end if
        read (t(a:b), *, iostat=ios) idx
        if (ios /= 0 .or. verify(trim(adjustl(t(a:b))), '0123456789') /= 0 .or. idx2 == -1) then
          call refuse('one integer index or a section, e.g. '//trim(name)//'(2) or '//trim(name)//'(2:5)')
          return
        end if
        if (s == 0) idx2 = idx
        if (idx < 1 .or. idx2 > length .or. idx2 < idx) then
          call refuse('the index is outside 1..'//int_str(length))
          return
        end if
        span = idx2 - idx + 1
      end if
      ! the values: tokens between blanks and commas (a quoted string is one token in t)
      p0 = eq(k) + 1; p1 = ns(k + 1) - 1
      nval = 0; sep = .true.  ! a comma before any value is a null value
      i = p0
      do while (i <= p1)
        if (t(i:i) == ' ') then
          i = i + 1; cycle
        end if
        if (t(i:i) == ',') then
          if (sep) then
            call refuse('a null value (two commas, or a comma first) keeps the default: give a value')
            return
          end if
          sep = .true.; i = i + 1; cycle
        end if
        j = i
        do while (j < p1)
          if (t(j + 1:j + 1) == ' ' .or. t(j + 1:j + 1) == ',') exit
          j = j + 1
        end do
        ! r*c: r copies of c
        rep = 1; s = index(t(i:j), '*')
        if (s > 0) then
          s = i + s - 1
          if (s == i .or. verify(t(i:s - 1), '0123456789') /= 0 .or. s == j) then
            call refuse('a repeat is written r*value with r a count and a value after it')
            return
          end if
          read (t(i:s - 1), *, iostat=ios) rep
          if (ios /= 0 .or. rep < 1) then
            call refuse('a repeat is written r*value with r a count of 1 or more')
            return
          end if
          a = s + 1
        else
          a = i
        end if
        if (.not. value_ok(kind, t(a:j), o(a:j))) then
          select case (kind)
          case ('r')
            call refuse('expected a real number, e.g. 0.5 or 1.0e-3')
          case ('i')
            call refuse('expected an integer')
          case ('l')
            call refuse('expected a logical, .true. or .false.')
          case default
            call refuse("a string is written in quotes, e.g. "//trim(name)//" = 'text'")
          end select
          return
        end if
        nval = nval + rep; sep = .false.
        i = j + 1
      end do
      if (nval == 0) then  ! `name =` and then the next name or the closing '/'
        call refuse('no value (a null value keeps the default; give one or leave the line out)')
        return
      end if
      if (nval > 1 .and. (length == 0 .or. (indexed .and. span == 1))) then
        call refuse('one value per name or index (write '//trim(name)//'(k) = value for each k, '// &
                    'or give the section '//trim(name)//'(i:j))')
        return
      end if
      if (indexed .and. nval > span) then
        call refuse(int_str(nval)//' values for the '//int_str(span)//' elements of the section')
        return
      end if
      if (nval > max(length, 1)) then
        call refuse(int_str(nval)//' values for an array of '//int_str(length))
        return
      end if
    end do

  contains

    subroutine refuse(why)
      character(len=*), intent(in) :: why
      ierr = ERR_CASE
      msg = trim(path)//': '//item//' (line '//int_str(count(starts <= ns(k)))//'): '//why
    end subroutine refuse

  end subroutine items_check

  !> Whether the token (tk as scanned: quoted characters 'q', lower case; ok: as written) is a
  !> value of the kind 'r', 'i', 'l' or 's'.
  logical function value_ok(kind, tk, ok)
    character, intent(in) :: kind
    character(len=*), intent(in) :: tk, ok
    integer :: i, n, digits
    value_ok = .false.
    n = len(tk)
    if (n == 0) return
    select case (kind)
    case ('s')
      value_ok = n >= 2 .and. (ok(1:1) == "'" .or. ok(1:1) == '"') .and. ok(n:n) == ok(1:1)
    case ('l')
      select case (tk)
      case ('t', 'f', '.true.', '.false.', '.t.', '.f.', 'true', 'false')
        value_ok = .true.
      end select
    case ('i')
      i = 1
      if (tk(1:1) == '+' .or. tk(1:1) == '-') i = 2
      value_ok = i <= n .and. verify(tk(i:n), '0123456789') == 0
    case ('r')  ! [sign] digits [. [digits]] | . digits, then [e|d [sign] digits]
      i = 1
      if (tk(1:1) == '+' .or. tk(1:1) == '-') i = 2
      digits = 0
      do while (i <= n)
        if (verify(tk(i:i), '0123456789') /= 0) exit
        i = i + 1; digits = digits + 1
      end do
      if (i <= n) then
        if (tk(i:i) == '.') then
          i = i + 1
          do while (i <= n)
            if (verify(tk(i:i), '0123456789') /= 0) exit
            i = i + 1; digits = digits + 1
          end do
        end if
      end if
      if (digits == 0) return
      if (i <= n) then
        if (tk(i:i) /= 'e' .and. tk(i:i) /= 'd') return
        i = i + 1
        if (i <= n) then
          if (tk(i:i) == '+' .or. tk(i:i) == '-') i = i + 1
        end if
        if (i > n) return
        if (verify(tk(i:n), '0123456789') /= 0) return
      end if
      value_ok = .true.
    end select
  end function value_ok

  !> After gfortran's namelist read failed: find the first assignment of the case file that does not
  !> read on its own and name it (gfortran's own message for a bad value is often "End of file").
  subroutine diagnose(lines, path, emsg)
    character(len=*), intent(in) :: lines(:)
    character(len=*), intent(in) :: path
    character(len=MSG_LEN), intent(inout) :: emsg
    include 'sph2p_nml_decl.inc'
    character(len=8192) :: body, item
    integer :: line_of(8192), starts(1024), nstart, lineno, i, j, blen, ios2, q, e, it
    character(len=4096) :: line
    character(len=400) :: iom2
    character(len=256) :: key, word
    character :: quote
    logical :: inside, done
    body = ''; blen = 0; inside = .false.; done = .false.; lineno = 0
    do while (.not. done .and. lineno < size(lines))
      lineno = lineno + 1
      line = lines(lineno)
      ! strip a comment (a '!' outside quotes) and find the group's start and end
      quote = ' '
      do i = 1, len_trim(line)
        if (quote /= ' ') then
          if (line(i:i) == quote) quote = ' '
          cycle
        end if
        select case (line(i:i))
        case ("'", '"')
          quote = line(i:i)
        case ('!')
          line(i:) = ''; exit
        case ('&')
          if (.not. inside) then
            inside = .true.; line(1:i + 5) = ''  ! '&sph2p'
          end if
        case ('/')
          if (inside) then
            line(i:) = ''; done = .true.; exit
          end if
        end select
      end do
      if (.not. inside) cycle
      j = len_trim(line)
      if (blen + j + 1 > len(body)) exit
      body(blen + 1:blen + j + 1) = line(1:j)//' '
      line_of(blen + 1:blen + j + 1) = lineno
      blen = blen + j + 1
    end do
    ! items start at the name before each '=' outside quotes
    nstart = 0; quote = ' '
    do i = 1, blen
      if (quote /= ' ') then
        if (body(i:i) == quote) quote = ' '
        cycle
      end if
      if (body(i:i) == "'" .or. body(i:i) == '"') then
        quote = body(i:i); cycle
      end if
      if (body(i:i) /= '=') cycle
      j = i - 1
      do while (j > 0)
        if (body(j:j) /= ' ') exit
        j = j - 1
      end do
      do while (j > 0)
        if (index('abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_()%', body(j:j)) == 0) exit
        j = j - 1
      end do
      if (nstart < size(starts)) then
        nstart = nstart + 1; starts(nstart) = j + 1
      end if
    end do
    do it = 1, nstart
      e = blen
      if (it < nstart) e = starts(it + 1) - 1
      item = adjustl(body(starts(it):e))
      j = len_trim(item)
      if (j > 0) then  ! the separating comma belongs to no value
        if (item(j:j) == ',') item(j:j) = ' '
      end if
      ! a namelist read from an internal file: the group around the one item
      write (line, '(a)') '&sph2p '//trim(item)//' /'
      read (line, nml=sph2p, iostat=ios2, iomsg=iom2)
      if (ios2 == 0) cycle
      q = index(item, '=')
      ! gfortran says "Cannot match namelist object name X" both for an unknown name X and for a
      ! value X it cannot read: it is an unknown name only when X is the item's name
      key = lower(adjustl(item(1:q - 1)))
      if (index(key, '(') > 0) key = key(1:index(key, '(') - 1)
      i = index(iom2, 'object name ')
      word = ''
      if (i > 0) word = lower(adjustl(iom2(i + 12:)))
      if (i > 0 .and. trim(word) == trim(key)) then
        write (emsg, '(a,a,a,i0,a,a)') 'unknown parameter ', trim(adjustl(item(1:q - 1))), ' (line ', &
          line_of(starts(it)), ' of ', trim(path)//'); `sph2p params CASE` lists the names'
      else
        write (emsg, '(a,a,a,a,a,i0,a,a)') 'the value of ', trim(adjustl(item(1:q - 1))), &
          ' cannot be read: ', trim(item), ' (line ', line_of(starts(it)), ' of ', trim(path)//')'
      end if
      return
    end do
  end subroutine diagnose

  !> A letter, digit or _ (a character of a Fortran name).
  elemental logical function word_char(ch)
    character, intent(in) :: ch
    word_char = (ch >= 'a' .and. ch <= 'z') .or. (ch >= '0' .and. ch <= '9') .or. ch == '_'
  end function word_char

  !> The lines of text file `path` (each at most 4096 characters), for an internal namelist read.
  subroutine read_lines(path, lines, ierr, msg)
    character(len=*), intent(in) :: path
    character(len=4096), allocatable, intent(out) :: lines(:)
    integer, intent(out) :: ierr
    character(len=MSG_LEN), intent(out) :: msg
    integer :: u, ios, n, k, stat
    character(len=4096) :: line
    character(len=400) :: iom
    ierr = ERR_OK; msg = ''
    open (newunit=u, file=path, status='old', action='read', iostat=ios, iomsg=iom)
    if (ios /= 0) then
      ierr = ERR_IO; msg = 'cannot open case file '//trim(path)//': '//trim(iom); return
    end if
    n = 0
    do
      read (u, '(a)', iostat=ios) line
      if (ios /= 0) exit
      n = n + 1
    end do
    allocate (lines(max(n, 1)), stat=stat)
    if (stat /= 0) then
      close (u); ierr = ERR_IO; msg = 'cannot hold case file '//trim(path)//' in memory'; return
    end if
    lines = ''
    rewind (u, iostat=ios)
    do k = 1, n
      read (u, '(a)', iostat=ios, iomsg=iom) lines(k)
      if (ios /= 0) then
        close (u); ierr = ERR_IO; msg = 'cannot read case file '//trim(path)//': '//trim(iom); return
      end if
    end do
    close (u)
  end subroutine read_lines

  !> Write c as a namelist &sph2p to `path` (the resolved case).
  subroutine case_write(path, c, ierr, msg)
    character(len=*), intent(in) :: path
    type(case_t), intent(in) :: c
    integer, intent(out) :: ierr
    character(len=MSG_LEN), intent(out) :: msg
    include 'sph2p_nml_decl.inc'
    integer :: nml_k  ! the index of the array loops of sph2p_nml_from.inc / sph2p_nml_to.inc
    integer :: u, ios
    character(len=400) :: iom
    type(case_t) :: d
    ierr = ERR_OK; msg = ''
    d = c
    include 'sph2p_nml_from.inc'
    open (newunit=u, file=path, status='replace', action='write', iostat=ios, iomsg=iom)
    if (ios /= 0) then
      ierr = ERR_IO; msg = 'cannot write '//trim(path)//': '//trim(iom); return
    end if
    write (u, nml=sph2p, iostat=ios, iomsg=iom)
    close (u)
    if (ios /= 0) then
      ierr = ERR_IO; msg = 'cannot write '//trim(path)//': '//trim(iom)
    end if
  end subroutine case_write

  !> Check every parameter (params_check, generated from the table) and the rules across
  !> parameters: dx smaller than the tank, blocks inside it, periodic sides without walls, some fluid.
  subroutine case_validate(c, ierr, msg)
    type(case_t), intent(in) :: c
    integer, intent(out) :: ierr
    character(len=MSG_LEN), intent(out) :: msg
    integer :: k, i
    real(dp) :: slack, rb
    call params_check(c, ierr, msg)
    if (ierr /= ERR_OK) return
    ierr = ERR_CASE
    if (len_trim(c%name) == 0 .or. verify(trim(c%name), NAME_CHARS) /= 0) then
      msg = "name = '"//trim(c%name)//"': expected 1 to 64 characters among letters, digits and _ . + -"
      return
    end if
    if (c%dx > min(c%tank_width, c%tank_height)) then
      msg = 'dx = '//real_str(c%dx)//': must be smaller than the tank (tank_width = '// &
            real_str(c%tank_width)//', tank_height = '//real_str(c%tank_height)//' m)'; return
    end if
    call rules_check(c, ierr, msg)  ! the rules across parameters (schema.RULES)
    if (ierr /= ERR_OK) return
    ierr = ERR_CASE
    slack = 1.0e-9_dp*max(c%tank_width, c%tank_height)
    do k = 1, MAXB
      select case (c%block_shape(k))
      case (SHAPE_RECT)
        if (.not. (c%block_x1(k) > c%block_x0(k))) then
          msg = 'block_x1('//int_str(k)//') = '//real_str(c%block_x1(k))//': must be > block_x0('// &
                int_str(k)//') = '//real_str(c%block_x0(k))//' (rect '//int_str(k)//')'; return
        end if
        if (.not. (c%block_y1(k) > c%block_y0(k))) then
          msg = 'block_y1('//int_str(k)//') = '//real_str(c%block_y1(k))//': must be > block_y0('// &
                int_str(k)//') = '//real_str(c%block_y0(k))//' (rect '//int_str(k)//')'; return
        end if
        if (c%block_x0(k) < -slack .or. c%block_y0(k) < -slack .or. &
            c%block_x1(k) > c%tank_width + slack .or. c%block_y1(k) > c%tank_height + slack) then
          msg = 'block '//int_str(k)//' (block_x0, block_x1, block_y0, block_y1): must lie inside the '// &
                'tank [0, tank_width] x [0, tank_height]'; return
        end if
      case (SHAPE_CIRCLE)
        if (.not. (c%block_r(k) > 0.0_dp)) then
          msg = 'block_r('//int_str(k)//') = '//real_str(c%block_r(k))//': circle '//int_str(k)// &
                ' needs a radius > 0 m'; return
        end if
        rb = c%block_r(k)*(1.0_dp + abs(c%block_eps(k)))  ! the largest radius of the boundary
        if (c%block_x0(k) - rb < -slack .or. c%block_y0(k) - rb < -slack .or. &
            c%block_x0(k) + rb > c%tank_width + slack .or. &
            c%block_y0(k) + rb > c%tank_height + slack) then
          msg = 'block '//int_str(k)//' (block_x0, block_y0, block_r, block_eps): circle '//int_str(k)// &
                ' must lie inside the tank'; return
        end if
      end select
    end do
    do k = 1, MAXB
      select case (c%solid_shape(k))
      case (SOLID_POLYGON, SOLID_POLYLINE)
        if (c%solid_first(k) < 1 .or. c%solid_last(k) < c%solid_first(k) + &
            merge(2, 1, c%solid_shape(k) == SOLID_POLYGON)) then
          msg = 'solid_first('//int_str(k)//') = '//int_str(c%solid_first(k))//', solid_last('// &
                int_str(k)//') = '//int_str(c%solid_last(k))//': solid '//int_str(k)//' needs '// &
                trim(merge('3 vertices', '2 vertices', c%solid_shape(k) == SOLID_POLYGON))// &
                ' or more, vertex_x/vertex_y(solid_first .. solid_last) with 1 <= solid_first'; return
        end if
      case (SOLID_RECT)
        if (.not. (c%solid_x1(k) > c%solid_x0(k) .and. c%solid_y1(k) > c%solid_y0(k))) then
          msg = 'solid '//int_str(k)//" (solid_x0, solid_x1, solid_y0, solid_y1): a 'rect' needs "// &
                'solid_x1 > solid_x0 and solid_y1 > solid_y0'; return
        end if
      case (SOLID_CIRCLE)
        if (.not. (c%solid_r(k) > 0.0_dp)) then
          msg = 'solid_r('//int_str(k)//') = '//real_str(c%solid_r(k))//": a 'circle' needs a radius > 0 m"
          return
        end if
      end select
      if (c%solid_shape(k) /= SOLID_NONE .and. c%solid_motion(k) == MOTION_TABLE) then
        if (c%solid_table_first(k) < 1 .or. c%solid_table_last(k) < c%solid_table_first(k) + 1) then
          msg = 'solid_table_first('//int_str(k)//') = '//int_str(c%solid_table_first(k))// &
                ', solid_table_last('//int_str(k)//') = '//int_str(c%solid_table_last(k))// &
                ": a 'table' motion needs 2 samples or more, table_*(solid_table_first .. "// &
                'solid_table_last) with 1 <= solid_table_first'; return
        end if
        do i = c%solid_table_first(k) + 1, c%solid_table_last(k)
          if (.not. (c%table_t(i) > c%table_t(i - 1))) then
            msg = 'table_t('//int_str(i)//') = '//real_str(c%table_t(i))//': must be later than table_t('// &
                  int_str(i - 1)//') = '//real_str(c%table_t(i - 1))//' (the samples of solid '// &
                  int_str(k)//')'; return
          end if
        end do
      end if
      if (c%solid_shape(k) /= SOLID_NONE .and. c%solid_motion(k) == MOTION_RAMP .and. &
          .not. (c%solid_t1(k) > c%solid_t0(k))) then
        msg = 'solid_t1('//int_str(k)//') = '//real_str(c%solid_t1(k))//': must be later than solid_t0('// &
              int_str(k)//') = '//real_str(c%solid_t0(k)); return
      end if
    end do
    call probes_check(c, ierr, msg)
    if (ierr /= ERR_OK) return
    ierr = ERR_CASE
    if (all(c%block_shape == SHAPE_NONE) .and. .not. c%fill_air) then
      msg = 'block_shape: no block is defined and fill_air = .false., so the case has no fluid '// &
            "particle; set block_shape(1) = 'rect' (or 'circle') or fill_air = .true."; return
    end if
    ierr = ERR_OK; msg = ''
  end subroutine case_validate

  !> Refuse probes that cannot be read (the words of the table's checks): a value given to a slot
  !> without a kind or to a kind that does not use it, a load probe without its solid, a probe on
  !> a solid that is not defined, a probe outside the tank, a sensor face that leaves it. The
  !> probes are measured in Python (sph2p.probes) from the frames; the check is the core's so
  !> that sph2p-solver and sph2p run refuse the same case.
  subroutine probes_check(c, ierr, msg)
    type(case_t), intent(in) :: c
    integer, intent(out) :: ierr
    character(len=MSG_LEN), intent(out) :: msg
    type(case_t) :: d  ! the defaults
    integer :: k, kind, s
    real(dp) :: slack, w, h, x, y, half, e(2, 2)
    logical :: uses(5)  ! x, y, size, phase, solid
    character(len=*), parameter :: SLOT(5) = &
                       [character(len=11) :: 'probe_x', 'probe_y', 'probe_size', 'probe_phase', 'probe_solid']
    ierr = ERR_CASE
    w = c%tank_width; h = c%tank_height
    slack = 1.0e-9_dp*max(w, h)
    do k = 1, MAXB
      kind = c%probe_kind(k)
      select case (kind)
      case (PROBE_PRESSURE)
        uses = [.true., .true., .true., .false., .true.]
      case (PROBE_GAUGE)
        uses = [.true., .false., .false., .true., .false.]
      case (PROBE_FORCE_X, PROBE_FORCE_Y)
        uses = [.false., .false., .false., .false., .true.]
      case (PROBE_MOMENT)
        uses = [.true., .true., .false., .false., .true.]
      case default
        uses = .false.
      end select
      do s = 1, 5
        if (uses(s) .or. slot_default(s)) cycle
        msg = trim(SLOT(s))//'('//int_str(k)//') = '//slot_text(s)//': '
        if (kind == PROBE_NONE) then
          msg = trim(msg)//' probe '//int_str(k)//' has no probe_kind (set probe_kind('//int_str(k)// &
                ") = 'pressure' or 'gauge')"
        else
          msg = trim(msg)//' a '//trim(PROBE_KIND_NAMES(kind))//' probe does not use it'
        end if
        return
      end do
      if (kind == PROBE_NONE) cycle
      if ((kind == PROBE_FORCE_X .or. kind == PROBE_FORCE_Y .or. kind == PROBE_MOMENT) .and. &
          c%probe_solid(k) == 0) then
        msg = 'probe_solid('//int_str(k)//') = 0: a '//trim(PROBE_KIND_NAMES(kind))//' probe reads the '// &
              'load on a solid (set probe_solid('//int_str(k)//") to the solid's number)"
        return
      end if
      s = c%probe_solid(k)
      if (s > 0) then
        if (c%solid_shape(s) == SOLID_NONE) then
          msg = 'probe_solid('//int_str(k)//') = '//int_str(s)//': solid '//int_str(s)// &
                ' is not defined (set solid_shape('//int_str(s)//'), or probe_solid('//int_str(k)// &
                ') = 0 for a sensor fixed in space)'
          return
        end if
      end if
      if (kind == PROBE_FORCE_X .or. kind == PROBE_FORCE_Y) cycle
      x = c%probe_x(k); y = c%probe_y(k)
      if (x < -slack .or. x > w + slack) then
        msg = 'probe_x('//int_str(k)//') = '//real_str(x)//': probe '//int_str(k)// &
              ' must lie inside the tank, 0 <= value <= tank_width = '//real_str(w)//' m'
        return
      end if
      if ((kind == PROBE_PRESSURE .or. kind == PROBE_MOMENT) .and. (y < -slack .or. y > h + slack)) then
        msg = 'probe_y('//int_str(k)//') = '//real_str(y)//': probe '//int_str(k)// &
              ' must lie inside the tank, 0 <= value <= tank_height = '//real_str(h)//' m'
        return
      end if
      if (kind == PROBE_PRESSURE .and. c%probe_size(k) > 0.0_dp) then
        ! the face's two ends, along the nearest side of the tank (vertical beside a side wall)
        half = 0.5_dp*c%probe_size(k)
        if (min(x, w - x) <= min(y, h - y)) then
          e = reshape([x, y - half, x, y + half], [2, 2])
        else
          e = reshape([x - half, y, x + half, y], [2, 2])
        end if
        if (any(e < -slack) .or. any(e(1, :) > w + slack) .or. any(e(2, :) > h + slack)) then
          msg = 'probe_size('//int_str(k)//') = '//real_str(c%probe_size(k))//': the face of probe '// &
                int_str(k)//' ('//real_str(c%probe_size(k))//' m along the nearest side of the tank, '// &
                'centred on ('//real_str(x)//', '//real_str(y)//') m) leaves the tank'
          return
        end if
      end if
    end do
    ierr = ERR_OK; msg = ''

  contains

    logical function slot_default(s)  ! the slot holds its default (case_t's)
      integer, intent(in) :: s
      select case (s)
      case (1)
        slot_default = c%probe_x(k) == d%probe_x(k)
      case (2)
        slot_default = c%probe_y(k) == d%probe_y(k)
      case (3)
        slot_default = c%probe_size(k) == d%probe_size(k)
      case (4)
        slot_default = c%probe_phase(k) == d%probe_phase(k)
      case default
        slot_default = c%probe_solid(k) == d%probe_solid(k)
      end select
    end function slot_default

    function slot_text(s) result(v)
      integer, intent(in) :: s
      character(len=:), allocatable :: v
      select case (s)
      case (1)
        v = real_str(c%probe_x(k))
      case (2)
        v = real_str(c%probe_y(k))
      case (3)
        v = real_str(c%probe_size(k))
      case (4)
        v = int_str(c%probe_phase(k))
      case default
        v = int_str(c%probe_solid(k))
      end select
    end function slot_text

  end subroutine probes_check

  !> The code of option `name` given as `text` (case and surrounding blanks ignored): its 1-based
  !> index in `choices`; ierr = ERR_CASE naming the value and `allowed` when it is none of them.
  subroutine opt_code(name, text, choices, allowed, code, ierr, msg, index)
    character(len=*), intent(in) :: name, text, allowed
    character(len=*), intent(in) :: choices(:)
    integer, intent(inout) :: code
    integer, intent(out) :: ierr
    character(len=MSG_LEN), intent(out) :: msg
    integer, intent(in), optional :: index
    integer :: k
    character(len=len(text)) :: t
    ierr = ERR_OK; msg = ''
    t = lower(adjustl(text))
    do k = 1, size(choices)
      if (trim(t) == trim(choices(k))) then
        code = k; return
      end if
    end do
    ierr = ERR_CASE
    if (present(index)) then
      msg = name//'('//int_str(index)//") = '"//trim(adjustl(text))//"': expected "//allowed
    else
      msg = name//" = '"//trim(adjustl(text))//"': expected "//allowed
    end if
  end subroutine opt_code

  !> The name of option code `code` in `choices` ('?' when out of range).
  pure function opt_name(choices, code) result(s)
    character(len=*), intent(in) :: choices(:)
    integer, intent(in) :: code
    character(len=len(choices)) :: s
    s = '?'
    if (code >= 1 .and. code <= size(choices)) s = choices(code)
  end function opt_name
end module sph2p_case
