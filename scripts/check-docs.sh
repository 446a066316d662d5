#!/usr/bin/env bash
# Checks the Markdown documentation (README.md and docs/*.md):
#   - every relative link points to a file or folder that exists, and every #anchor to a heading
#     of its page (GitHub's anchor rule);
#   - README.md has at most 150 lines;
#   - with a built binary (HANDTRACK_BINARY, else build/src/app/handtrack when it exists), every
#     `handtrack COMMAND --flag ...` line in the code blocks of README.md and docs/cli.md names a
#     command and flags that the binary's --help lists.
# Exits 1 naming every problem as FILE:LINE. Needs bash and a POSIX awk only.
set -euo pipefail
cd "$(dirname "$0")/.."
export LC_ALL=C

max_readme_lines=150
pages=(README.md docs/*.md)
problems=0
problem() { echo "check-docs: $*" >&2; problems=$((problems + 1)); }

# The anchors of a page's headings, one per line, outside fenced code: the heading text with
# links reduced to their text, lower-cased, ASCII punctuation other than '-' and '_' dropped,
# spaces turned into '-'; a repeated anchor gets -1, -2, ... as on GitHub.
anchors() {
  awk '
    /^[ \t]*(```|~~~)/ { fence = !fence; next }
    fence { next }
    /^#+[ \t]/ {
      h = $0
      sub(/^#+[ \t]+/, "", h); sub(/[ \t]+#+[ \t]*$/, "", h); sub(/[ \t]+$/, "", h)
      while (match(h, /\[[^]]*\]\([^)]*\)/)) {
        link = substr(h, RSTART, RLENGTH); sub(/\]\(.*$/, "", link)
        h = substr(h, 1, RSTART - 1) substr(link, 2) substr(h, RSTART + RLENGTH)
      }
      h = tolower(h)
      gsub(/[!-,.\/:-@[-^`{-~]/, "", h)
      gsub(/ /, "-", h)
      print (h in seen) ? h "-" seen[h] : h
      seen[h]++
    }' "$1"
}

# "LINE<TAB>TARGET" for every inline link [text](target) and reference definition [x]: target,
# outside fenced code and code spans.
links() {
  awk '
    /^[ \t]*(```|~~~)/ { fence = !fence; next }
    fence { next }
    {
      line = $0
      gsub(/`[^`]*`/, "", line)
      if (match(line, /^[ \t]*\[[^]]+\]:[ \t]*[^ \t]+/)) {
        def = substr(line, RSTART, RLENGTH); sub(/^[^]]*\]:[ \t]*/, "", def)
        print NR "\t" def
      }
      while (match(line, /\]\([^)]*\)/)) {
        target = substr(line, RSTART + 2, RLENGTH - 3)
        sub(/^[ \t]+/, "", target); sub(/[ \t].*$/, "", target)
        sub(/^</, "", target); sub(/>$/, "", target)
        print NR "\t" target
        line = substr(line, RSTART + RLENGTH)
      }
    }' "$1"
}

for page in "${pages[@]}"; do
  dir="$(dirname "$page")"
  while IFS=$'\t' read -r line target; do
    case "$target" in
      "" ) problem "$page:$line: empty link target"; continue ;;
      [a-zA-Z]*:*) continue ;;  # http:, https:, mailto: ...: not checked here
    esac
    path="${target%%#*}"
    anchor=""
    [[ "$target" == *"#"* ]] && anchor="${target#*#}"
    if [[ -z "$path" ]]; then
      file="$page"
    elif [[ "$path" == /* ]]; then
      file=".$path"
    else
      file="$dir/$path"
    fi
    if [[ ! -e "$file" ]]; then
      problem "$page:$line: link to '$target': $file does not exist"
      continue
    fi
    if [[ -n "$anchor" ]]; then
      if [[ "$file" != *.md || -d "$file" ]]; then
        problem "$page:$line: link to '$target': an anchor into a file that is not Markdown"
      elif ! anchors "$file" | grep -qxF -- "$anchor"; then
        problem "$page:$line: link to '$target': $file has no heading with the anchor #$anchor"
      fi
    fi
  done < <(links "$page")
done

readme_lines=$(wc -l < README.md)
if (( readme_lines > max_readme_lines )); then
  problem "README.md: $readme_lines lines, more than $max_readme_lines (move the rest to docs/)"
fi

binary="${HANDTRACK_BINARY:-build/src/app/handtrack}"
if [[ -x "$binary" ]]; then
  declare -A help=()
  # The commands: the names under "Subcommands:" of `handtrack --help`.
  commands=" $("$binary" --help | awk '/^Subcommands:/ { on = 1; next } on && NF { print $1 }' |
               tr '\n' ' ')"
  for page in README.md docs/cli.md; do
    while IFS=$'\t' read -r line command; do
      read -r -a words <<< "$command"
      sub="${words[1]:-}"
      if [[ "$commands" != *" $sub "* ]]; then
        problem "$page:$line: 'handtrack $sub' is not a command of $binary"
        continue
      fi
      [[ -n "${help[$sub]+set}" ]] || help[$sub]="$("$binary" "$sub" --help)"

      for word in "${words[@]:2}"; do
        [[ "$word" == "#"* ]] && break
        [[ "$word" == --* ]] || continue
        flag="${word%%=*}"
        grep -qE -- "(^|[ ,])$flag( |$)" <<< "${help[$sub]}" ||
          problem "$page:$line: 'handtrack $sub' has no flag $flag ($binary $sub --help)"
      done
    done < <(awk '
      /^[ \t]*(```|~~~)/ { fence = !fence; next }
      fence && $1 == "handtrack" { print NR "\t" $0 }' "$page")
  done
else
  echo "check-docs: no binary at $binary: commands in README.md and docs/cli.md not checked"
fi

if (( problems > 0 )); then
  echo "check-docs: $problems problem(s)" >&2
  exit 1
fi
echo "check-docs: ${#pages[@]} pages, every link resolves; README.md has $readme_lines lines"
