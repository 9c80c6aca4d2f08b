# an escape sequence that would clear the terminal
plant:
  q: 0.6
name: "\e[2J\e[H"
